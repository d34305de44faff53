// pistex: the structure layer's placement (docs/METHOD.md §21, docs/FORMAT.md §9): the lattice,
// the patches' hash, offsets and flips, and the blending weights, from `model.structure` (the
// Rust `ShaderStructure`). Written after the model's source (pistex.wgsl) for a model with a
// layer, before structure.wgsl (a photo's detail texture) or the material's reading of its
// groups' detail (material.wgsl).
//
// Twins in Rust (crates/pistex/src/structure.rs): structure_triangle is Lattice::triangle,
// structure_centre Lattice::vertex, structure_patch Layer::patch_of, structure_flip Patch::at,
// structure_beta_slopes Lattice::triangle_with_slopes. Points are relative to the origin the model
// was written for (Texture::shader_words_at): the lattice's coordinates of that origin are split
// into whole vertices (`origin_ids`) and a small rest.

// The triangle of the lattice around p: its vertices relative to the origin's vertex, and their
// barycentric weights.
struct StructureTriangle {
    v: array<vec2<i32>, 3>,
    beta: vec3<f32>,
    // 1 for the lower triangle (vertices (i, j), (i, j + 1), (i + 1, j)), 0 for the upper.
    lower: bool,
}

fn structure_triangle(p: vec2<f32>) -> StructureTriangle {
    let s = model.structure;
    let bl = p.y * s.lattice.y;
    let a = s.origin.x + p.x * s.lattice.x - 0.5 * bl;
    let b = s.origin.y + bl;
    let fi = floor(a);
    let fj = floor(b);
    let i = i32(fi);
    let j = i32(fj);
    let fa = a - fi;
    let fb = b - fj;
    let z = 1.0 - fa - fb;
    if (z > 0.0) {
        return StructureTriangle(array<vec2<i32>, 3>(vec2<i32>(i, j), vec2<i32>(i, j + 1), vec2<i32>(i + 1, j)), vec3<f32>(z, fb, fa), true);
    }
    return StructureTriangle(array<vec2<i32>, 3>(vec2<i32>(i + 1, j + 1), vec2<i32>(i + 1, j), vec2<i32>(i, j + 1)), vec3<f32>(-z, 1.0 - fb, 1.0 - fa), false);
}

// floor(f + e·k) for f = f_hi + f_lo and e = e_hi + e_lo split so that f_hi + e_hi·k is exact in
// f32: the same whole pixel as the f64 arithmetic of Lattice::vertex but within a few 1e-8 of a
// tie.
fn structure_floor(f: vec2<f32>, e: vec2<f32>, k: f32) -> f32 {
    let s1 = f.x + e.x * k;
    let whole = floor(s1);
    return whole + floor((s1 - whole) + (f.y + e.y * k));
}

// The centre of vertex v (relative to the origin's vertex) in whole exemplar pixels, relative to
// the origin.
fn structure_centre(v: vec2<i32>) -> vec2<f32> {
    let s = model.structure;
    let k = f32(v.x) + 0.5 * f32(v.y);
    let cx = structure_floor(s.centre.xy, s.edge.xy, k);
    let cy = structure_floor(s.centre.zw, s.edge.zw, f32(v.y));
    return s.origin.zw + vec2<f32>(cx, cy);
}

// The patch of vertex v: its offset into the detail (texels) and its flip bits.
fn structure_patch(v: vec2<i32>) -> vec3<u32> {
    let s = model.structure;
    let ids = s.origin_ids.xy + v;
    let h = hash32(hash32(s.info.z ^ bitcast<u32>(ids.x)) ^ bitcast<u32>(ids.y));
    var flip = 0u;
    if (s.info.w == 1u) {
        flip = hash32(h + 2u) >> 29u;
    }
    return vec3<u32>(h % s.size.x, hash32(h + 1u) % s.size.y, flip);
}

// A vector of the patch's frame (a difference of points) in the detail's: the flip bits t swap the
// axes (1), then negate x (2) and y (4).
fn structure_flip(d_in: vec2<f32>, t: u32) -> vec2<f32> {
    var d = d_in;
    if ((t & 1u) != 0u) {
        d = d.yx;
    }
    if ((t & 2u) != 0u) {
        d.x = -d.x;
    }
    if ((t & 4u) != 0u) {
        d.y = -d.y;
    }
    return d;
}

// b^n by repeated multiplication, as the Rust `power`.
fn structure_power(b: f32, n: u32) -> f32 {
    var v = 1.0;
    for (var k = 0u; k < n; k++) {
        v *= b;
    }
    return v;
}

// A vertex's share of a point's weight, or 0 below STRUCTURE_MIN_WEIGHT (Rust `share`).
fn structure_share(w: vec3<f32>) -> vec3<f32> {
    return select(w, vec3<f32>(0.0), w < vec3<f32>(STRUCTURE_MIN_WEIGHT));
}

// The weights of the triangle's vertices: β^γ normalised to sum 1, those below
// STRUCTURE_MIN_WEIGHT left out, then divided by their 2-norm (variance-preserving blending); 0 for
// a vertex left out, whose patch is not read.
fn structure_weights(beta: vec3<f32>) -> vec3<f32> {
    let g = model.structure.info.y;
    let pw = vec3<f32>(structure_power(beta.x, g), structure_power(beta.y, g), structure_power(beta.z, g));
    let w = structure_share(pw / (pw.x + pw.y + pw.z));
    return w / sqrt(w.x * w.x + w.y * w.y + w.z * w.z);
}

// The layer's share under a footprint of `footprint` exemplar pixels per pixel (Layer::lod's alpha).
fn structure_alpha(footprint: f32) -> f32 {
    var lambda = 0.0;
    if (footprint > 1.0) {
        lambda = log2(footprint);
    }
    let fade = model.structure.lattice.zw;
    if (lambda >= fade.y) {
        return 0.0;
    }
    return clamp((fade.y - lambda) / (fade.y - fade.x), 0.0, 1.0);
}

// The layer's share α and mip level `l + t` for a footprint of `footprint` exemplar pixels per
// pixel (Layer::lod: half a level, STRUCTURE_LOD_BIAS, finer than log2 of the footprint), or with
// 0 the level of detail the model was written with (`structure.lod`).
fn structure_lod(footprint: f32) -> vec2<f32> {
    let s = model.structure;
    if (footprint > 0.0) {
        let level = max(log2(max(footprint, 1.0)) - STRUCTURE_LOD_BIAS, 0.0);
        return vec2<f32>(structure_alpha(footprint), min(level, f32(s.size.z - 1u)));
    }
    return s.lod.xy;
}

// The slopes of the barycentric weights per exemplar pixel (Lattice::triangle_with_slopes).
fn structure_beta_slopes(lower: bool) -> array<vec2<f32>, 3> {
    let l = model.structure.lattice;
    let da = vec2<f32>(l.x, -0.5 * l.y);
    let db = vec2<f32>(0.0, l.y);
    if (lower) {
        return array<vec2<f32>, 3>(-da - db, db, da);
    }
    return array<vec2<f32>, 3>(da + db, -db, -da);
}


// The blend factors of a triangle's vertices and their slopes per exemplar pixel:
// κ_k = p_k/‖p‖ with p_k = β_k^γ (0 for a vertex with no share), ∂κ_k = (∂p_k·‖p‖ − p_k·∂‖p‖)/‖p‖².
struct StructureBlend {
    k: vec3<f32>,
    dk: array<vec2<f32>, 3>,
}

fn structure_blend(tri: StructureTriangle) -> StructureBlend {
    let gamma = model.structure.info.y;
    let dbeta = structure_beta_slopes(tri.lower);
    var pw: vec3<f32>;
    var dpw: array<vec2<f32>, 3>;
    for (var n = 0u; n < 3u; n++) {
        pw[n] = structure_power(tri.beta[n], gamma);
        dpw[n] = (f32(gamma) * structure_power(tri.beta[n], gamma - 1u)) * dbeta[n];
    }
    let w = structure_share(pw / (pw.x + pw.y + pw.z));
    for (var n = 0u; n < 3u; n++) {
        if (w[n] == 0.0) {
            pw[n] = 0.0;
            dpw[n] = vec2<f32>(0.0);
        }
    }
    let n2 = dot(pw, pw);
    let norm = sqrt(n2);
    let dn = (pw.x * dpw[0] + pw.y * dpw[1] + pw.z * dpw[2]) / norm;
    let wnorm = sqrt(dot(w, w));
    var b: StructureBlend;
    for (var n = 0u; n < 3u; n++) {
        if (w[n] != 0.0) {
            b.k[n] = w[n] / wnorm;
            b.dk[n] = (dpw[n] * norm - pw[n] * dn) / n2;
        }
    }
    return b;
}

// The four texels of mip `level` around u (level-0 texels) and the fractions between them
// (Layer::taps): `x0y0` holds x0, y0, x1, y1, the texels wrapped to the level's size.
struct StructureTexels {
    x0y0: vec4<i32>,
    f: vec2<f32>,
    scale: f32,
}

fn structure_texels(level: i32, u: vec2<f32>) -> StructureTexels {
    let scale = exp2(-f32(level));
    let w = i32(model.structure.size.x) >> u32(level);
    let h = i32(model.structure.size.y) >> u32(level);
    let g = u * scale - vec2<f32>(0.5);
    let f0 = floor(g);
    let x0 = rem_euclid(i32(f0.x), w);
    let y0 = rem_euclid(i32(f0.y), h);
    let x1 = select(x0 + 1, 0, x0 + 1 == w);
    let y1 = select(y0 + 1, 0, y0 + 1 == h);
    return StructureTexels(vec4<i32>(x0, y0, x1, y1), g - f0, scale);
}

// The bilinear sample between the texels t00 (x0, y0), t10, t01, t11 with its slopes per level-0
// texel: value, ∂/∂u, ∂/∂v per channel (Layer::sample_with_slopes).
struct StructureTaps {
    value: vec3<f32>,
    du: vec3<f32>,
    dv: vec3<f32>,
}

fn structure_bilinear(q: StructureTexels, t00: vec3<f32>, t10: vec3<f32>, t01: vec3<f32>, t11: vec3<f32>) -> StructureTaps {
    let top = t00 + q.f.x * (t10 - t00);
    let bottom = t01 + q.f.x * (t11 - t01);
    let dxt = t10 - t00;
    let dxb = t11 - t01;
    return StructureTaps(top + q.f.y * (bottom - top), (dxt + q.f.y * (dxb - dxt)) * q.scale, (bottom - top) * q.scale);
}
