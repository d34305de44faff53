// pistex: the structure layer of a photo's model (docs/METHOD.md §21, docs/FORMAT.md §9),
// written after pistex.wgsl and structure_lattice.wgsl for a model with a layer; a model without
// one gets the two functions `structure` and `structure_gradient` as stubs that add nothing.
//
// The detail image is the texture `detail` (rgba16float, the layer's mips as mip levels, channels
// in r, g, b) read through `detail_sampler` (linear minification, magnification and mip
// filtering, repeat addressing). Twins in Rust: `structure` is the sum Layer::add adds,
// structure_taps Layer::sample_with_slopes, structure_gradient Layer::add_with_gradient.

// The layer's value at p, added to the channel sums before the transfer curves: one filtered
// fetch per vertex of the triangle with a share (at most 3), at the mip level `l + t` the CPU's
// Layer::lod gives. A footprint > 0 picks that level (λ = log2 footprint) and fades the layer;
// 0 reads it at the model's own level of detail (`model.structure.lod`: full resolution, or a
// filtered model's). The level is passed to `textureSampleLevel` rather than left to
// `textureSampleGrad`, whose mip selection drivers may approximate (docs/SHADERS.md).
fn structure(p: vec2<f32>, footprint: f32) -> vec3<f32> {
    let s = model.structure;
    let al = structure_lod(footprint);
    let alpha = al.x;
    let lod = al.y;
    if (!(alpha > 0.0)) {
        return vec3<f32>(0.0);
    }
    let t = structure_triangle(p);
    let k = structure_weights(t.beta);
    let inv = 1.0 / vec2<f32>(s.size.xy);
    var acc = vec3<f32>(0.0);
    for (var n = 0u; n < 3u; n++) {
        if (k[n] > 0.0) {
            let v = t.v[n];
            let pt = structure_patch(v);
            let u = structure_flip(p - structure_centre(v), pt.z) + vec2<f32>(pt.xy);
            acc += k[n] * textureSampleLevel(detail, detail_sampler, u * inv, lod).xyz;
        }
    }
    return alpha * acc;
}

// The bilinear sample of mip `level` at u (level-0 texels) with its slopes, from four texel loads.
fn structure_taps(level: i32, u: vec2<f32>) -> StructureTaps {
    let q = structure_texels(level, u);
    let t00 = textureLoad(detail, q.x0y0.xy, level).xyz;
    let t10 = textureLoad(detail, q.x0y0.zy, level).xyz;
    let t01 = textureLoad(detail, q.x0y0.xw, level).xyz;
    let t11 = textureLoad(detail, q.x0y0.zw, level).xyz;
    return structure_bilinear(q, t00, t10, t01, t11);
}

// The layer's value at p at the model's own level of detail and its gradient per exemplar pixel,
// exact for the function `structure(p, 0.0)` computes on bilinear texels (Layer::add_with_gradient).
fn structure_gradient(p: vec2<f32>) -> Gradient {
    let s = model.structure;
    let alpha = s.lod.x;
    if (!(alpha > 0.0)) {
        return Gradient(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    }
    let tri = structure_triangle(p);
    let b = structure_blend(tri);
    let level = i32(floor(s.lod.y));
    let t = s.lod.y - f32(level);
    var acc = vec3<f32>(0.0);
    var ax = vec3<f32>(0.0);
    var ay = vec3<f32>(0.0);
    for (var n = 0u; n < 3u; n++) {
        if (b.k[n] != 0.0) {
            let v = tri.v[n];
            let pt = structure_patch(v);
            let u = structure_flip(p - structure_centre(v), pt.z) + vec2<f32>(pt.xy);
            var x = structure_taps(level, u);
            if (t > 0.0) {
                let x2 = structure_taps(level + 1, u);
                x = StructureTaps(mix(x.value, x2.value, t), mix(x.du, x2.du, t), mix(x.dv, x2.dv, t));
            }
            // ∂X/∂p = ∂X/∂u · ∂u/∂p, ∂u/∂p the patch's flip: its columns are the flipped axes.
            let jx = structure_flip(vec2<f32>(1.0, 0.0), pt.z);
            let jy = structure_flip(vec2<f32>(0.0, 1.0), pt.z);
            acc += b.k[n] * x.value;
            ax += b.dk[n].x * x.value + b.k[n] * (x.du * jx.x + x.dv * jx.y);
            ay += b.dk[n].y * x.value + b.k[n] * (x.du * jy.x + x.dv * jy.y);
        }
    }
    return Gradient(alpha * acc, alpha * ax, alpha * ay);
}
