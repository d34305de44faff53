// pistex: evaluation of a material (docs/METHOD.md §18, docs/SHADERS.md "Materials"), written after
// the model's source (pistex.wgsl), whose functions it calls.
//
// A material's decorrelated channels come in groups of three, each group a `Model` of its own
// (`groups`, Material::shader_words); channel r is channel r % 3 of group r / 3. The header that
// `pistex::shader::material_wgsl` writes before the sources declares, from the material:
//   MATERIAL_GROUPS, MATERIAL_CHANNELS (real channels), MATERIAL_OUTPUTS (the maps' channels),
//   MATERIAL_COHERENT_BANDS (bands with a coherence factor; 0 without band coherence),
//   groups: array<Model, MATERIAL_GROUPS> (uniform, or private with the numbers baked in),
//   material_mix: outputs × channels, row-major (output j = Σ_c mix[j·C + c] · v_c),
//   material_lo, material_hi: the clamp of each output,
//   material_coherence: per band i the lower-triangular factor L_i, C × C row-major,
//   and `var<private> model: Model`, whose `info` and `flags` (the tile edge, the tiling, the
//   band layout: every group's) the model's noise functions read.
// Twins in Rust: material_sample is Material::eval_with_gradient (values and gradients, with
// Material::coherent_sums_with_gradient's band loop); material_normal is normal_from_gradient.

const MATERIAL_LANES: u32 = MATERIAL_GROUPS * 3u;

// Every output of a material at one point and its gradient per exemplar pixel.
struct MaterialSample {
    values: array<f32, MATERIAL_OUTPUTS>,
    dx: array<f32, MATERIAL_OUTPUTS>,
    dy: array<f32, MATERIAL_OUTPUTS>,
}

fn material_gain(r: u32, i: u32) -> f32 {
    return groups[r / 3u].channels[r % 3u].gains[i / 4u][i % 4u];
}

// Whether group g gives band i a non-zero gain on any channel (Texture's active bands: a band
// without one has no noise in the group, so it adds none to another channel's mixed sum either).
fn material_active(g: u32, i: u32) -> bool {
    for (var c = 0u; c < groups[g].info.x; c++) {
        if (groups[g].channels[c].gains[i / 4u][i % 4u] != 0.0) {
            return true;
        }
    }
    return false;
}

// The material at p (exemplar pixels), bands finer than `footprint` faded out (band_fade; 0: none),
// with the analytic gradient of every output (0 where an output is clamped).
fn material_sample(p: vec2<f32>, footprint: f32) -> MaterialSample {
    // Every group shares the tile, the tiling and the band layout: group 0's are read. Only the
    // fields the noise functions read are written (a copy of the whole model costs the shader
    // compilers dearly).
    model.info = groups[0].info;
    model.flags = groups[0].flags;
    model.origin = groups[0].origin;
    model.origin_lattice = groups[0].origin_lattice;
    var z: array<f32, MATERIAL_LANES>;
    var zx: array<f32, MATERIAL_LANES>;
    var zy: array<f32, MATERIAL_LANES>;
    var s = f32(model.flags.w);
    for (var i = 0u; i < model.info.y; i++) {
        let fade = band_fade(i, footprint);
        if (fade > 0.0) {
            let b = band_lattice(p, s, i);
            // Each channel's unit-gain noise of band i (Texture::band_noise_with_gradient).
            var noise: array<vec3<f32>, MATERIAL_LANES>;
            for (var r = 0u; r < MATERIAL_CHANNELS; r++) {
                if (i < groups[r / 3u].channels[r % 3u].kind.y && material_active(r / 3u, i)) {
                    let v = band_taps_gradient(b, groups[r / 3u].channels[r % 3u].offsets[i]);
                    noise[r] = vec3<f32>(v.x, v.y * s, v.z * s);
                }
            }
            // Shared between the channels by the band's coherence factor, then the gains.
            for (var r = 0u; r < MATERIAL_CHANNELS; r++) {
                let g = fade * material_gain(r, i);
                if (g != 0.0) {
                    var mixed = noise[r];
                    if (i < MATERIAL_COHERENT_BANDS) {
                        mixed = vec3<f32>(0.0);
                        for (var e = 0u; e <= r; e++) {
                            mixed += material_coherence[(i * MATERIAL_CHANNELS + r) * MATERIAL_CHANNELS + e] * noise[e];
                        }
                    }
                    z[r] += g * mixed.x;
                    zx[r] += g * mixed.y;
                    zy[r] += g * mixed.z;
                }
            }
        }
        s *= 0.5;
    }
    // The structure layer's detail (material_structure.wgsl; nothing without a layer).
    let st = material_structure(p, footprint);
    for (var r = 0u; r < MATERIAL_LANES; r++) {
        z[r] += st.z[r];
        zx[r] += st.zx[r];
        zy[r] += st.zy[r];
    }
    // Each channel's transfer curve, with its group's numbers (transfer_with_slope).
    var v: array<f32, MATERIAL_LANES>;
    var vx: array<f32, MATERIAL_LANES>;
    var vy: array<f32, MATERIAL_LANES>;
    for (var g = 0u; g < MATERIAL_GROUPS; g++) {
        for (var c = 0u; c < groups[g].info.x; c++) {
            let r = 3u * g + c;
            let curve = groups[g].channels[c].curve;
            let q = groups[g].channels[c].cubics[curve_interval(curve, z[r])];
            let t = curve_with_slope(curve, groups[g].channels[c].tails, groups[g].channels[c].kind.x == 1u, groups[g].channels[c].range, q, z[r]);
            v[r] = t.x;
            vx[r] = t.y * zx[r];
            vy[r] = t.y * zy[r];
        }
    }
    // Rotated into the maps' channels and clamped to each output's range.
    var out: MaterialSample;
    for (var j = 0u; j < MATERIAL_OUTPUTS; j++) {
        var sum = 0.0;
        var gx = 0.0;
        var gy = 0.0;
        for (var c = 0u; c < MATERIAL_CHANNELS; c++) {
            let a = material_mix[j * MATERIAL_CHANNELS + c];
            sum += a * v[c];
            gx += a * vx[c];
            gy += a * vy[c];
        }
        let lo = material_lo[j];
        let hi = material_hi[j];
        let inside = sum >= lo && sum <= hi;
        out.values[j] = clamp(sum, lo, hi);
        out.dx[j] = select(0.0, gx, inside);
        out.dy[j] = select(0.0, gy, inside);
    }
    return out;
}

// The tangent-space normal of the height Σ_j weights[j] · output_j raised by `strength` exemplar
// pixels per unit, from the sample's gradient: normalize(−k h_x, ±k h_y, 1), `green` = 1 for
// OpenGL (green up), −1 for DirectX (normal_from_gradient).
fn material_normal(m: MaterialSample, weights: array<f32, MATERIAL_OUTPUTS>, strength: f32, green: f32) -> vec3<f32> {
    var hx = 0.0;
    var hy = 0.0;
    for (var j = 0u; j < MATERIAL_OUTPUTS; j++) {
        hx += weights[j] * m.dx[j];
        hy += weights[j] * m.dy[j];
    }
    return normalize(vec3<f32>(-strength * hx, green * strength * hy, 1.0));
}
