// pistex: evaluation of a procedural texture model (docs/FORMAT.md), the one shader source.
//
// The Model and Channel structs are `pistex::ShaderModel` and `pistex::ShaderChannel` (a test checks
// every member's offset). Every function here has a Rust twin in the pistex crate, of the same name where Rust has a free
// function or method (`cell`, `wrap3`, `taps_2d`, `taps_3d`, `hash32`, `corner_offset`,
// `blend_corners`, `blended_taps`, `blend_corners_3d`, `corner_offset_3d`, `blended_band_3d`,
// `phase_gain_3d`, `band_fade`, `eval`, `eval_filtered`, `eval_3d`, `eval_with_gradient`,
// `taps_2d_gradient`, `blended_taps_gradient`); `transfer` is
// `TransferCurve::eval` (or `mean + z`), `finish` the private `Texture::finish`. Tests compare them. The model's numbers are in `model` (a uniform buffer,
// or a private variable with the numbers baked in, see `pistex shader --bind`), the noise tiles in
// `tile_2d` (r32float, n wide; texel (x, y) = coefficient x + n·y; n rows, or for an anisotropic
// model n rows per band, band i's tile from row offsets[i].w) and `tile_3d` (n3³).
//
// Exported through naga to GLSL, GLSL ES, HLSL, MSL and SPIR-V; no hand-written second copy.

// The structure layer's functions `structure` and `structure_gradient` follow this source:
// structure.wgsl for a model with a layer, stubs that add nothing for one without.
//
// The constants MAX_BANDS, MAX_INTERVALS, SAMPLE_PHASE, BLEND_CELL, INV_SQRT3 and EXACT_LIMIT are
// written before this source from the Rust constants of the same meaning (`pistex::shader::prelude`).

struct Channel {
    // RGB axis of the channel (w unused).
    axis: vec4<f32>,
    // Transfer curve: z0, 1/step, step, number of intervals (K − 1).
    curve: vec4<f32>,
    // Tails: q_0, m_0, q_{K−1}, m_{K−1}; for a Gaussian channel x is the mean.
    tails: vec4<f32>,
    // x: 0 = quantiles, 1 = Gaussian; y: the channel's band count.
    kind: vec4<u32>,
    // The output's clamp: min, max (∓3.4e38 for none), 0, 0.
    range: vec4<f32>,
    // Gain of each band on the 2D tile (w_i/σ_M, or w_i for a Gaussian channel), 4 per vec4.
    gains: array<vec4<f32>, MAX_BANDS / 4u>,
    // Gain of each band on the 3D tile.
    gains_3d: array<vec4<f32>, MAX_BANDS / 4u>,
    // Per band: 2D tile offset x, y, the blending key hash32(salt), first row of its tile in tile_2d.
    offsets: array<vec4<u32>, MAX_BANDS>,
    // Per band: 3D tile offset x, y, z, 0.
    offsets_3d: array<vec4<u32>, MAX_BANDS>,
    // Per interval j of the transfer curve: c0 + t(c1 + t(c2 + t·c3)).
    cubics: array<vec4<f32>, MAX_INTERVALS>,
}

struct Model {
    // channels, bands (the largest count), tile edge n, 3D tile edge n3.
    info: vec4<u32>,
    // x: tiling (0 periodic, 1 blend); y: 1 if solid bands carry phase gains; z: solid tiling
    // (0 periodic, 1 blend); w: tile coefficients per pixel in band 0 (1 Cook–DeRose, 2 isotropic).
    flags: vec4<u32>,
    // The 3D tile's phase coefficients k0..k7 (Tile::phase_coefficients).
    solid_phase: array<vec4<f32>, 2>,
    // The clamp of the output colour: the photo's RGB minimum and maximum (w unused).
    rgb_min: vec4<f32>,
    rgb_max: vec4<f32>,
    channels: array<Channel, 3>,
    // Per band, the split of the origin the points are relative to (ShaderModel::with_origin,
    // docs/METHOD.md §20): e.x, e.y (the origin less the band's shift) and the shift modulo the
    // tile edge; all 0 for absolute points.
    origin: array<vec4<f32>, MAX_BANDS>,
    // Per band, the blending-lattice shift of the origin's split (x, y).
    origin_lattice: array<vec4<i32>, MAX_BANDS>,
    // The same for the solid texture: e (xyz), the shift modulo the 3D tile edge, the lattice shift.
    origin_3d: array<vec4<f32>, MAX_BANDS>,
    origin_3d_tile: array<vec4<f32>, MAX_BANDS>,
    origin_3d_lattice: array<vec4<i32>, MAX_BANDS>,
    // The structure layer (structure.wgsl; all zero without one).
    structure: Structure,
}

// The structure layer's numbers (pistex::ShaderStructure, docs/SHADERS.md).
struct Structure {
    // 1 with a layer, the weight exponent γ, the hash key hash32(seed), 1 if patches flip.
    info: vec4<u32>,
    // The detail image's width and height in texels, its mip levels, 0.
    size: vec4<u32>,
    // 1/e_x, 1/e_y of the lattice, the fade's start and end (log2 of the footprint).
    lattice: vec4<f32>,
    // e_x hi, lo, e_y hi, lo (hi with 8 fractional bits).
    edge: vec4<f32>,
    // The origin vertex's centre fractions: x hi, lo, y hi, lo.
    centre: vec4<f32>,
    // The origin's lattice coordinates less its vertex (a, b), the vertex's centre less the origin.
    origin: vec4<f32>,
    // The origin's lattice vertex (a, b), 0, 0.
    origin_ids: vec4<i32>,
    // The level of detail of `eval`: alpha, mip level, 0, 0.
    lod: vec4<f32>,
    // e_x as the words of an f64 (read on the CPU only).
    edge_f64: vec4<u32>,
}

struct Cell {
    mid: i32,
    w: vec3<f32>,
}

struct BlendCorners {
    ids: array<vec2<i32>, 3>,
    weights: vec3<f32>,
    norm: f32,
}

struct BlendCorners3 {
    ids: array<vec3<i32>, 4>,
    weights: vec4<f32>,
    norm: f32,
}

fn rem_euclid(a: i32, n: i32) -> i32 {
    let r = a % n;
    return select(r, r + n, r < 0);
}

// The cell index mid = ceil(v − 0.5) of `v` on the tile grid of one axis (tile of edge n), and
// the spline parameter t = mid − (v − 0.5).
fn cell_position(v_in: f32, n: u32) -> vec2<f32> {
    var v = v_in;
    if (abs(v) >= EXACT_LIMIT) {
        let nf = f32(n);
        v = v - nf * floor(v / nf);
    }
    let mid = ceil(v - 0.5);
    return vec2<f32>(mid, mid - (v - 0.5));
}

// Where `v` falls on the tile grid of one axis (tile of edge n).
fn cell(v_in: f32, n: u32) -> Cell {
    let q = cell_position(v_in, n);
    let mid = q.x;
    let t = q.y;
    let w0 = 0.5 * t * t;
    let w2 = 0.5 * (1.0 - t) * (1.0 - t);
    return Cell(i32(mid), vec3<f32>(w0, 1.0 - w0 - w2, w2));
}

// Tile indices (mid + offset + f) mod n for f = −1, 0, 1.
fn wrap3(c: Cell, offset: u32, n: u32) -> vec3<i32> {
    let ni = i32(n);
    let m = rem_euclid(c.mid + i32(offset % n), ni);
    let below = select(m - 1, ni - 1, m == 0);
    let above = select(m + 1, 0, m + 1 == ni);
    return vec3<i32>(below, m, above);
}

// One band of 2D wavelet noise: 9 taps of the tile whose first row in tile_2d is `base`.
fn taps_2d(cx: Cell, cy: Cell, offset: vec2<u32>, base: u32) -> f32 {
    let n = model.info.z;
    let ix = wrap3(cx, offset.x, n);
    let iy = wrap3(cy, offset.y, n);
    var sum = 0.0;
    for (var j = 0; j < 3; j++) {
        let r = iy[j] + i32(base);
        let row = cx.w.x * textureLoad(tile_2d, vec2<i32>(ix.x, r), 0).r
            + cx.w.y * textureLoad(tile_2d, vec2<i32>(ix.y, r), 0).r
            + cx.w.z * textureLoad(tile_2d, vec2<i32>(ix.z, r), 0).r;
        sum += cy.w[j] * row;
    }
    return sum;
}

// One band of 3D wavelet noise: 27 taps.
fn taps_3d(cx: Cell, cy: Cell, cz: Cell, offset: vec3<u32>) -> f32 {
    let n = model.info.w;
    let ix = wrap3(cx, offset.x, n);
    let iy = wrap3(cy, offset.y, n);
    let iz = wrap3(cz, offset.z, n);
    var sum = 0.0;
    for (var k = 0; k < 3; k++) {
        var plane = 0.0;
        for (var j = 0; j < 3; j++) {
            let r = vec2<i32>(iy[j], iz[k]);
            let row = cx.w.x * textureLoad(tile_3d, vec3<i32>(ix.x, r), 0).r
                + cx.w.y * textureLoad(tile_3d, vec3<i32>(ix.y, r), 0).r
                + cx.w.z * textureLoad(tile_3d, vec3<i32>(ix.z, r), 0).r;
            plane += cy.w[j] * row;
        }
        sum += cz.w[k] * plane;
    }
    return sum;
}

// "lowbias32" (C. Wellons 2018).
fn hash32(x_in: u32) -> u32 {
    var x = x_in;
    x ^= x >> 16u;
    x *= 0x7feb352du;
    x ^= x >> 15u;
    x *= 0x846ca68bu;
    x ^= x >> 16u;
    return x;
}

// Tile offset of blending corner `id` of a band with key hash32(salt).
fn corner_offset(id: vec2<i32>, key: u32, n: u32) -> vec2<u32> {
    let h = hash32(bitcast<u32>(id.x) ^ hash32(bitcast<u32>(id.y) ^ key));
    return vec2<u32>(h % n, (h >> 16u) % n);
}

// The corners k with their ids moved by a lattice shift (Split2::corners).
fn shift_corners(k: BlendCorners, shift: vec2<i32>) -> BlendCorners {
    var m = k;
    for (var j = 0; j < 3; j++) {
        m.ids[j] += shift;
    }
    return m;
}

// The blending triangle around band coordinates u (FORMAT.md §4b).
fn blend_corners(u: vec2<f32>) -> BlendCorners {
    let ux = u.x / BLEND_CELL;
    let uy = u.y / BLEND_CELL;
    let sx = ux - uy * INV_SQRT3;
    let sy = uy * (2.0 * INV_SQRT3);
    let bxf = floor(sx);
    let byf = floor(sy);
    let fx = sx - bxf;
    let fy = sy - byf;
    let bx = i32(bxf);
    let by = i32(byf);
    let z = 1.0 - fx - fy;
    var ids: array<vec2<i32>, 3>;
    var w: vec3<f32>;
    if (z > 0.0) {
        ids = array<vec2<i32>, 3>(vec2<i32>(bx, by), vec2<i32>(bx, by + 1), vec2<i32>(bx + 1, by));
        w = vec3<f32>(z, fy, fx);
    } else {
        ids = array<vec2<i32>, 3>(vec2<i32>(bx + 1, by + 1), vec2<i32>(bx + 1, by), vec2<i32>(bx, by + 1));
        w = vec3<f32>(-z, 1.0 - fy, 1.0 - fx);
    }
    return BlendCorners(ids, w, 1.0 / sqrt(dot(w, w)));
}

// One blended band: three lookups at the corners' offsets, variance kept.
fn blended_taps(k: BlendCorners, cx: Cell, cy: Cell, offset: vec2<u32>, key: u32, base: u32) -> f32 {
    let n = model.info.z;
    var ids = k.ids;
    var sum = 0.0;
    for (var i = 0; i < 3; i++) {
        let h = corner_offset(ids[i], key, n);
        let o = vec2<u32>((offset.x + h.x) % n, (offset.y + h.y) % n);
        sum += k.weights[i] * taps_2d(cx, cy, o, base);
    }
    return sum * k.norm;
}

// The blending simplex around 3D band coordinates u (FORMAT.md §7): Texture's blend_corners_3d.
fn blend_corners_3d(u: vec3<f32>) -> BlendCorners3 {
    let a = u / BLEND_CELL;
    let skew = (a.x + a.y + a.z) * (1.0 / 3.0);
    let s = a + vec3<f32>(skew);
    let b = floor(s);
    let f = s - b;
    let base = vec3<i32>(b);
    var order: vec3<u32>;
    if (f.x >= f.y) {
        if (f.y >= f.z) {
            order = vec3<u32>(0u, 1u, 2u);
        } else if (f.x >= f.z) {
            order = vec3<u32>(0u, 2u, 1u);
        } else {
            order = vec3<u32>(2u, 0u, 1u);
        }
    } else if (f.y < f.z) {
        order = vec3<u32>(2u, 1u, 0u);
    } else if (f.x < f.z) {
        order = vec3<u32>(1u, 2u, 0u);
    } else {
        order = vec3<u32>(1u, 0u, 2u);
    }
    var ids = array<vec3<i32>, 4>(base, base, base, base);
    for (var k = 0u; k < 3u; k++) {
        for (var j = k + 1u; j < 4u; j++) {
            ids[j][order[k]] += 1;
        }
    }
    let fo = vec3<f32>(f[order.x], f[order.y], f[order.z]);
    let w = vec4<f32>(1.0 - fo.x, fo.x - fo.y, fo.y - fo.z, fo.z);
    return BlendCorners3(ids, w, 1.0 / sqrt(dot(w, w)));
}

// Tile offset (xyz) and depth phase (w) of 3D blending corner `id` of a band with key
// hash32(salt): corner_offset_3d.
fn corner_offset_3d(id: vec3<i32>, key: u32, n: u32) -> vec4<f32> {
    let h = hash32(bitcast<u32>(id.x) ^ hash32(bitcast<u32>(id.y) ^ hash32(bitcast<u32>(id.z) ^ key)));
    let phase = f32(hash32(h) >> 8u) * (1.0 / 16777216.0);
    return vec4<f32>(f32(h % n), f32((h >> 10u) % n), f32((h >> 20u) % n), phase);
}

// One blended 3D band: four lookups at the corners' offsets and depth phases, each with its own
// phase gain, variance kept: blended_band_3d.
fn blended_band_3d(k: BlendCorners3, cx: Cell, cy: Cell, qz: f32, offset: vec3<u32>, key: u32) -> f32 {
    let n = model.info.w;
    var ids = k.ids;
    var sum = 0.0;
    for (var i = 0; i < 4; i++) {
        if (k.weights[i] == 0.0) {
            continue;
        }
        let h = corner_offset_3d(ids[i], key, n);
        let o = vec3<u32>((offset.x + u32(h.x)) % n, (offset.y + u32(h.y)) % n, (offset.z + u32(h.z)) % n);
        let cz = cell(qz + h.w, n);
        var pg = 1.0;
        if (model.flags.y == 1u) {
            pg = phase_gain_3d(cx, cy, cz);
        }
        sum += k.weights[i] * pg * taps_3d(cx, cy, cz, o);
    }
    return sum * k.norm;
}

// The value of channel c for the band sum z, clamped to the channel's range.
fn transfer(c: u32, z: f32) -> f32 {
    let range = model.channels[c].range;
    return clamp(transfer_unclamped(c, z), range.x, range.y);
}

// The curve (or mean + z) before the clamp to the channel's range.
fn transfer_unclamped(c: u32, z: f32) -> f32 {
    let tails = model.channels[c].tails;
    if (model.channels[c].kind.x == 1u) {
        return tails.x + z;
    }
    let curve = model.channels[c].curve;
    let z0 = curve.x;
    let s = (z - z0) * curve.y;
    let last = curve.w;
    if (s <= 0.0) {
        return tails.x + tails.y * (z - z0);
    }
    if (s >= last) {
        return tails.z + tails.w * (s - last) * curve.z;
    }
    let j = min(u32(s), u32(last) - 1u);
    let t = s - f32(j);
    let q = model.channels[c].cubics[j];
    return q.x + t * (q.y + t * (q.z + t * q.w));
}

fn gain(c: u32, i: u32) -> f32 {
    return model.channels[c].gains[i / 4u][i % 4u];
}

fn gain_3d(c: u32, i: u32) -> f32 {
    return model.channels[c].gains_3d[i / 4u][i % 4u];
}

// Transfer and recorrelation into RGB.
fn finish(z: vec3<f32>) -> vec3<f32> {
    var rgb = vec3<f32>(0.0);
    for (var c = 0u; c < model.info.x; c++) {
        rgb += model.channels[c].axis.xyz * transfer(c, z[c]);
    }
    return clamp(rgb, model.rgb_min.xyz, model.rgb_max.xyz);
}

// Band i's share under a pixel footprint of `footprint` exemplar pixels (0: no filtering): kept
// whole up to one tile coefficient per pixel (2^i px), faded out linearly by two.
fn band_fade(i: u32, footprint: f32) -> f32 {
    if (!(footprint > 0.0)) {
        return 1.0;
    }
    let spacing = exp2(f32(i));
    return clamp(2.0 - footprint / spacing, 0.0, 1.0);
}

// The colour at p (exemplar pixels), with bands finer than the footprint faded out.
fn eval_filtered(p: vec2<f32>, footprint: f32) -> vec3<f32> {
    let n = model.info.z;
    let blend = model.flags.x == 1u;
    var z = vec3<f32>(0.0);
    var s = f32(model.flags.w);
    for (var i = 0u; i < model.info.y; i++) {
        let fade = band_fade(i, footprint);
        if (fade > 0.0) {
            // The band coordinate split as Texture::band_noise splits it: the local part u sees
            // the blending lattice (its ids moved by the origin's lattice shift), the tile is read
            // at the shift's phase plus u.
            let org = model.origin[i];
            let u = (p + org.xy - vec2<f32>(0.5)) * s;
            let q = org.zw + u;
            let cx = cell(q.x + SAMPLE_PHASE, n);
            let cy = cell(q.y + SAMPLE_PHASE, n);
            let k = shift_corners(blend_corners(u), model.origin_lattice[i].xy);
            for (var c = 0u; c < model.info.x; c++) {
                let g = gain(c, i);
                if (g != 0.0 && i < model.channels[c].kind.y) {
                    let o = model.channels[c].offsets[i];
                    var v: f32;
                    if (blend) {
                        v = blended_taps(k, cx, cy, o.xy, o.z, o.w);
                    } else {
                        v = taps_2d(cx, cy, o.xy, o.w);
                    }
                    z[c] += fade * g * v;
                }
            }
        }
        s *= 0.5;
    }
    z += structure(p, footprint);
    return finish(z);
}

// The colour at p (exemplar pixels): Texture::eval.
fn eval(p: vec2<f32>) -> vec3<f32> {
    return eval_filtered(p, 0.0);
}

// 1/sqrt of a 3D band's variance at the cells' sampling phases, over σ_N²: phase_gain_3d.
fn phase_gain_3d(cx: Cell, cy: Cell, cz: Cell) -> f32 {
    let a = model.solid_phase[0];
    let b = model.solid_phase[1];
    let ux = 4.0 * cx.w.x * cx.w.z;
    let uy = 4.0 * cy.w.x * cy.w.z;
    let uz = 4.0 * cz.w.x * cz.w.z;
    let v = ((a.x + a.y * ux) + (a.z + a.w * ux) * uy) + ((b.x + b.y * ux) + (b.z + b.w * ux) * uy) * uz;
    return 1.0 / sqrt(v);
}

// The colour of the solid texture at p: Texture::eval_3d.
fn eval_3d(p: vec3<f32>) -> vec3<f32> {
    let n = model.info.w;
    var z = vec3<f32>(0.0);
    var s = f32(model.flags.w);
    for (var i = 0u; i < model.info.y; i++) {
        let u = (p + model.origin_3d[i].xyz - vec3<f32>(0.5)) * s;
        let q = model.origin_3d_tile[i].xyz + u + vec3<f32>(SAMPLE_PHASE);
        let cx = cell(q.x, n);
        let cy = cell(q.y, n);
        let cz = cell(q.z, n);
        var pg = 1.0;
        if (model.flags.y == 1u) {
            pg = phase_gain_3d(cx, cy, cz);
        }
        let blend = model.flags.z == 1u;
        var k = blend_corners_3d(u);
        let shift = model.origin_3d_lattice[i].xyz;
        for (var j = 0; j < 4; j++) {
            k.ids[j] += shift;
        }
        for (var c = 0u; c < model.info.x; c++) {
            let g = gain_3d(c, i);
            if (g != 0.0 && i < model.channels[c].kind.y) {
                let o = model.channels[c].offsets_3d[i].xyz;
                var v: f32;
                if (blend) {
                    v = blended_band_3d(k, cx, cy, q.z, o, model.channels[c].offsets[i].z);
                } else {
                    v = pg * taps_3d(cx, cy, cz, o);
                }
                z[c] += g * v;
            }
        }
        s *= 0.5;
    }
    return finish(z);
}

// A colour and its gradient per exemplar pixel: Texture::eval_with_gradient (docs/METHOD.md §17).
struct Gradient {
    value: vec3<f32>,
    dx: vec3<f32>,
    dy: vec3<f32>,
}

// The derivatives of a cell's three spline weights with respect to v: cell_with_slopes.
fn cell_slopes(v_in: f32, n: u32) -> vec3<f32> {
    let t = cell_position(v_in, n).y;
    return vec3<f32>(-t, 2.0 * t - 1.0, 1.0 - t);
}

// taps_2d with its gradient: (value, d/dv_x, d/dv_y), for the weights' slopes sx, sy.
fn taps_2d_gradient(cx: Cell, sx: vec3<f32>, cy: Cell, sy: vec3<f32>, offset: vec2<u32>, base: u32) -> vec3<f32> {
    let n = model.info.z;
    let ix = wrap3(cx, offset.x, n);
    let iy = wrap3(cy, offset.y, n);
    var out = vec3<f32>(0.0);
    for (var j = 0; j < 3; j++) {
        let r = iy[j] + i32(base);
        let t = vec3<f32>(
            textureLoad(tile_2d, vec2<i32>(ix.x, r), 0).r,
            textureLoad(tile_2d, vec2<i32>(ix.y, r), 0).r,
            textureLoad(tile_2d, vec2<i32>(ix.z, r), 0).r,
        );
        let h = cx.w.x * t.x + cx.w.y * t.y + cx.w.z * t.z;
        let dh = sx.x * t.x + sx.y * t.y + sx.z * t.z;
        out += vec3<f32>(cy.w[j] * h, cy.w[j] * dh, sy[j] * h);
    }
    return out;
}

// The derivatives of the blending weights with respect to u: blend_corners_with_slopes.
fn blend_corner_slopes(u: vec2<f32>) -> array<vec2<f32>, 3> {
    let ux = u.x / BLEND_CELL;
    let uy = u.y / BLEND_CELL;
    let sx = ux - uy * INV_SQRT3;
    let sy = uy * (2.0 * INV_SQRT3);
    let z = 1.0 - (sx - floor(sx)) - (sy - floor(sy));
    let dfx = vec2<f32>(1.0 / BLEND_CELL, -INV_SQRT3 / BLEND_CELL);
    let dfy = vec2<f32>(0.0, 2.0 * INV_SQRT3 / BLEND_CELL);
    let dz = -(dfx + dfy);
    if (z > 0.0) {
        return array<vec2<f32>, 3>(dz, dfy, dfx);
    }
    return array<vec2<f32>, 3>(-dz, -dfy, -dfx);
}

// blended_taps with its gradient (d/du): the norm's derivative included.
fn blended_taps_gradient(k: BlendCorners, dw: array<vec2<f32>, 3>, cx: Cell, sx: vec3<f32>, cy: Cell, sy: vec3<f32>, offset: vec2<u32>, key: u32, base: u32) -> vec3<f32> {
    let n = model.info.z;
    var ids = k.ids;
    var slopes = dw;
    var sum = 0.0;
    var dsum = vec2<f32>(0.0);
    var dss = vec2<f32>(0.0);
    for (var i = 0; i < 3; i++) {
        let h = corner_offset(ids[i], key, n);
        let o = vec2<u32>((offset.x + h.x) % n, (offset.y + h.y) % n);
        let t = taps_2d_gradient(cx, sx, cy, sy, o, base);
        let w = k.weights[i];
        sum += w * t.x;
        dsum += slopes[i] * t.x + w * t.yz;
        dss += w * slopes[i];
    }
    let norm3 = k.norm * k.norm * k.norm;
    return vec3<f32>(sum * k.norm, k.norm * dsum - norm3 * dss * sum);
}

// The value of channel c at z and its slope d value / dz (0 where the range clamps):
// TransferCurve::eval_with_slope, or mean + z with slope 1.
fn transfer_with_slope(c: u32, z: f32) -> vec2<f32> {
    let curve = model.channels[c].curve;
    let q = model.channels[c].cubics[curve_interval(curve, z)];
    return curve_with_slope(curve, model.channels[c].tails, model.channels[c].kind.x == 1u, model.channels[c].range, q, z);
}

// The interval of a transfer curve (Channel.curve) that z falls in, within the curve's intervals.
fn curve_interval(curve: vec4<f32>, z: f32) -> u32 {
    let s = (z - curve.x) * curve.y;
    return min(u32(max(s, 0.0)), max(u32(curve.w), 1u) - 1u);
}

// transfer_with_slope from a channel's numbers (Channel's curve, tails, kind.x == 1, range) and
// the cubic `q` of curve_interval(curve, z): what a material's shader calls with its groups'.
fn curve_with_slope(curve: vec4<f32>, tails: vec4<f32>, gaussian: bool, range: vec4<f32>, q: vec4<f32>, z: f32) -> vec2<f32> {
    var u = tails.x + z;
    var slope = 1.0;
    if (!gaussian) {
        let z0 = curve.x;
        let s = (z - z0) * curve.y;
        let last = curve.w;
        if (s <= 0.0) {
            u = tails.x + tails.y * (z - z0);
            slope = tails.y;
        } else if (s >= last) {
            u = tails.z + tails.w * (s - last) * curve.z;
            slope = tails.w;
        } else {
            let j = min(u32(s), u32(last) - 1u);
            let t = s - f32(j);
            u = q.x + t * (q.y + t * (q.z + t * q.w));
            slope = (q.y + t * (2.0 * q.z + t * 3.0 * q.w)) * curve.y;
        }
    }
    if (u < range.x || u > range.y) {
        slope = 0.0;
    }
    return vec2<f32>(clamp(u, range.x, range.y), slope);
}

// A band's lattice at p (band coefficients per pixel s) with what its gradient needs: the cells
// and their slopes, the blending corners and their weights' slopes.
struct BandLattice {
    cx: Cell,
    cy: Cell,
    sx: vec3<f32>,
    sy: vec3<f32>,
    k: BlendCorners,
    dw: array<vec2<f32>, 3>,
}

fn band_lattice(p: vec2<f32>, s: f32, i: u32) -> BandLattice {
    let n = model.info.z;
    let org = model.origin[i];
    let u = (p + org.xy - vec2<f32>(0.5)) * s;
    let q = org.zw + u + vec2<f32>(SAMPLE_PHASE);
    let k = shift_corners(blend_corners(u), model.origin_lattice[i].xy);
    return BandLattice(cell(q.x, n), cell(q.y, n), cell_slopes(q.x, n), cell_slopes(q.y, n), k, blend_corner_slopes(u));
}

// One channel's unit-gain band noise and its slopes per band coefficient (value, ∂/∂u, ∂/∂v) at
// the lattice b, with the channel's band offsets o (Channel.offsets[i]), blended or periodic.
fn band_taps_gradient(b: BandLattice, o: vec4<u32>) -> vec3<f32> {
    if (model.flags.x == 1u) {
        return blended_taps_gradient(b.k, b.dw, b.cx, b.sx, b.cy, b.sy, o.xy, o.z, o.w);
    }
    return taps_2d_gradient(b.cx, b.sx, b.cy, b.sy, o.xy, o.w);
}

// The colour at p and its analytic gradient per exemplar pixel: Texture::eval_with_gradient.
fn eval_with_gradient(p: vec2<f32>) -> Gradient {
    var z = vec3<f32>(0.0);
    var zx = vec3<f32>(0.0);
    var zy = vec3<f32>(0.0);
    var s = f32(model.flags.w);
    for (var i = 0u; i < model.info.y; i++) {
        let b = band_lattice(p, s, i);
        for (var c = 0u; c < model.info.x; c++) {
            let g = gain(c, i);
            if (g != 0.0 && i < model.channels[c].kind.y) {
                let v = band_taps_gradient(b, model.channels[c].offsets[i]);
                z[c] += g * v.x;
                zx[c] += g * (v.y * s);
                zy[c] += g * (v.z * s);
            }
        }
        s *= 0.5;
    }
    let st = structure_gradient(p);
    z += st.value;
    zx += st.dx;
    zy += st.dy;
    var rgb = vec3<f32>(0.0);
    var gx = vec3<f32>(0.0);
    var gy = vec3<f32>(0.0);
    for (var c = 0u; c < model.info.x; c++) {
        let t = transfer_with_slope(c, z[c]);
        let a = model.channels[c].axis.xyz;
        rgb += a * t.x;
        gx += a * (t.y * zx[c]);
        gy += a * (t.y * zy[c]);
    }
    let lo = model.rgb_min.xyz;
    let hi = model.rgb_max.xyz;
    let inside = (rgb >= lo) & (rgb <= hi);
    return Gradient(clamp(rgb, lo, hi), select(vec3<f32>(0.0), gx, inside), select(vec3<f32>(0.0), gy, inside));
}

// The tangent-space normal of the height `dot(weights, colour)` raised by `strength` exemplar
// pixels per unit, from the analytic gradient (docs/METHOD.md §18.3): normalize(−k h_x, ±k h_y, 1),
// `green` = 1 for OpenGL (green up), −1 for DirectX. With weights (0.299, 0.587, 0.114) the
// height is the luminance, a proxy for a photo without a height map.
fn height_normal(p: vec2<f32>, weights: vec3<f32>, strength: f32, green: f32) -> vec3<f32> {
    let g = eval_with_gradient(p);
    let hx = dot(weights, g.dx);
    let hy = dot(weights, g.dy);
    return normalize(vec3<f32>(-strength * hx, green * strength * hy, 1.0));
}
