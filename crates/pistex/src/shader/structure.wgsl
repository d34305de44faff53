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
    if (s.priority.z > 0.0) {
        var rho = s.lod.z;
        if (footprint > 0.0) {
            rho = structure_rho(log2(max(footprint, 1.0)));
        }
        return alpha * structure_prioritised(p, lod, rho);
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
    if (s.priority.z > 0.0) {
        return structure_prioritised_gradient(p);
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

// The shares w_k = β_k^γ / Σβ^γ of a triangle's vertices, 0 for those left out (Rust
// Layer::add_prioritised), and the powers β_k^γ.
struct StructureShares {
    w: vec3<f32>,
    pw: vec3<f32>,
}

fn structure_shares(beta: vec3<f32>) -> StructureShares {
    let g = model.structure.info.y;
    let pw = vec3<f32>(structure_power(beta.x, g), structure_power(beta.y, g), structure_power(beta.z, g));
    return StructureShares(structure_share(pw / (pw.x + pw.y + pw.z)), pw);
}

// The layer's value with priority blending (docs/FORMAT.md §9 "Priority") at mip level `lod`
// with priority's share `rho`, before the fade: the kept vertices' samples (the filtered fetches
// of `structure`), their factors 2^(e_k − e_max), the blend and its bias correction
// (Layer::add_prioritised).
fn structure_prioritised(p: vec2<f32>, lod: f32, rho: f32) -> vec3<f32> {
    let s = model.structure;
    let tri = structure_triangle(p);
    let w = structure_shares(tri.beta).w;
    let sh = rho * s.priority.x;
    let ch = u32(s.priority.y);
    let inv = 1.0 / vec2<f32>(s.size.xy);
    var x: array<vec3<f32>, 3>;
    var u: array<vec2<f32>, 3>;
    var e = vec3<f32>(0.0);
    for (var n = 0u; n < 3u; n++) {
        if (w[n] > 0.0) {
            let v = tri.v[n];
            let pt = structure_patch(v);
            u[n] = structure_flip(p - structure_centre(v), pt.z) + vec2<f32>(pt.xy);
            x[n] = textureSampleLevel(detail, detail_sampler, u[n] * inv, lod).xyz;
            e[n] = sh * x[n][ch];
        }
    }
    let pr = structure_priority(w, e);
    let qn = sqrt(dot(pr.q, pr.q));
    var acc = vec3<f32>(0.0);
    for (var n = 0u; n < 3u; n++) {
        if (pr.q[n] != 0.0) {
            acc += (pr.q[n] / qn) * x[n];
        }
    }
    let m = max(max(tri.beta.x, tri.beta.y), tri.beta.z);
    let ph = structure_phase(u[pr.top], i32(floor(lod)));
    let c = structure_correction(m, ph.v, rho);
    return (acc - c.offset) * c.gain;
}

// `structure_gradient` of a layer with priority blending: the value and its gradient per
// exemplar pixel, exact for the function `structure(p, 0.0)` computes on bilinear texels
// (Layer::add_prioritised with its derivatives).
fn structure_prioritised_gradient(p: vec2<f32>) -> Gradient {
    let s = model.structure;
    let alpha = s.lod.x;
    let rho = s.lod.z;
    let tri = structure_triangle(p);
    let gamma = s.info.y;
    let dbeta = structure_beta_slopes(tri.lower);
    let sw = structure_shares(tri.beta);
    let w = sw.w;
    let pw = sw.pw;
    var dp: array<vec2<f32>, 3>;
    for (var n = 0u; n < 3u; n++) {
        dp[n] = (f32(gamma) * structure_power(tri.beta[n], gamma - 1u)) * dbeta[n];
    }
    let sum = pw.x + pw.y + pw.z;
    let dsum = dp[0] + dp[1] + dp[2];
    let level = i32(floor(s.lod.y));
    let t = s.lod.y - f32(level);
    let sh = rho * s.priority.x;
    let ch = u32(s.priority.y);
    var x: array<vec3<f32>, 3>;
    var dxx: array<vec3<f32>, 3>;
    var dxy: array<vec3<f32>, 3>;
    var u: array<vec2<f32>, 3>;
    var flips = vec3<u32>(0u);
    var e = vec3<f32>(0.0);
    var de: array<vec2<f32>, 3>;
    for (var n = 0u; n < 3u; n++) {
        if (w[n] > 0.0) {
            let v = tri.v[n];
            let pt = structure_patch(v);
            u[n] = structure_flip(p - structure_centre(v), pt.z) + vec2<f32>(pt.xy);
            flips[n] = pt.z;
            var xt = structure_taps(level, u[n]);
            if (t > 0.0) {
                let x2 = structure_taps(level + 1, u[n]);
                xt = StructureTaps(mix(xt.value, x2.value, t), mix(xt.du, x2.du, t), mix(xt.dv, x2.dv, t));
            }
            let jx = structure_flip(vec2<f32>(1.0, 0.0), pt.z);
            let jy = structure_flip(vec2<f32>(0.0, 1.0), pt.z);
            x[n] = xt.value;
            dxx[n] = xt.du * jx.x + xt.dv * jx.y;
            dxy[n] = xt.du * jy.x + xt.dv * jy.y;
            e[n] = sh * x[n][ch];
            de[n] = sh * vec2<f32>(dxx[n][ch], dxy[n][ch]);
        }
    }
    let pr = structure_priority(w, e);
    let qn = sqrt(dot(pr.q, pr.q));
    // r_k = (p_k − c·Σp)·E_k, c = STRUCTURE_MIN_WEIGHT: κ_k = r_k/‖r‖, as q_k/‖q‖.
    var r = vec3<f32>(0.0);
    var dr: array<vec2<f32>, 3>;
    for (var n = 0u; n < 3u; n++) {
        if (pr.q[n] != 0.0) {
            let ek = exp2(e[n] - e[pr.top]);
            r[n] = (pw[n] - STRUCTURE_MIN_WEIGHT * sum) * ek;
            dr[n] = (dp[n] - STRUCTURE_MIN_WEIGHT * dsum) * ek + (r[n] * 0.6931472) * (de[n] - de[pr.top]);
        }
    }
    let n2 = dot(r, r);
    let nn = sqrt(n2);
    let dn = (r.x * dr[0] + r.y * dr[1] + r.z * dr[2]) / nn;
    var acc = vec3<f32>(0.0);
    var ax = vec3<f32>(0.0);
    var ay = vec3<f32>(0.0);
    for (var n = 0u; n < 3u; n++) {
        if (pr.q[n] != 0.0) {
            let kk = pr.q[n] / qn;
            let dk = (dr[n] * nn - r[n] * dn) / n2;
            acc += kk * x[n];
            ax += dk.x * x[n] + kk * dxx[n];
            ay += dk.y * x[n] + kk * dxy[n];
        }
    }
    var km = 0u;
    for (var n = 1u; n < 3u; n++) {
        if (tri.beta[n] > tri.beta[km]) {
            km = n;
        }
    }
    let m = tri.beta[km];
    let dm = dbeta[km];
    let ph = structure_phase(u[pr.top], level);
    let jx = structure_flip(vec2<f32>(1.0, 0.0), flips[pr.top]);
    let jy = structure_flip(vec2<f32>(0.0, 1.0), flips[pr.top]);
    let dv = vec2<f32>(ph.dv.x * jx.x + ph.dv.y * jx.y, ph.dv.x * jy.x + ph.dv.y * jy.y);
    let c = structure_correction(m, ph.v, rho);
    let value = (acc - c.offset) * c.gain;
    let gx = (ax - (c.dm_offset * dm.x + c.dv_offset * dv.x)) * c.gain + (acc - c.offset) * (c.dm_gain * dm.x + c.dv_gain * dv.x);
    let gy = (ay - (c.dm_offset * dm.y + c.dv_offset * dv.y)) * c.gain + (acc - c.offset) * (c.dm_gain * dm.y + c.dv_gain * dv.y);
    return Gradient(alpha * value, alpha * gx, alpha * gy);
}
