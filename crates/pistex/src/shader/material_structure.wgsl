// pistex: the structure layer of a material (docs/METHOD.md §21, docs/FORMAT.md §9), written
// after pistex.wgsl and structure_lattice.wgsl for a material with a layer; a material without one
// gets `material_structure` as a stub that adds nothing.
//
// Every group of three decorrelated channels has its slice of the one layer, placed alike (one
// lattice, hash and set of weights for all the maps, so they are cut in the same places): the
// placement is read from group 0's `structure`, and group g's detail is layer g of the texture
// array `material_detail` (rgba32float, the layer's mips as mip levels). The sums and their
// gradients are read from texel taps (4 per vertex, group and mip level), the exact slopes of the
// bilinear interpolation the normal map needs. Twin in Rust: Layer::add_with_gradient of each
// group's texture.

// The layer's share of every decorrelated channel's sum and its gradient.
struct MaterialStructure {
    z: array<f32, MATERIAL_LANES>,
    zx: array<f32, MATERIAL_LANES>,
    zy: array<f32, MATERIAL_LANES>,
}

// Group g's bilinear sample of mip `level` at u (level-0 texels) with its slopes.
fn material_structure_taps(g: u32, level: i32, u: vec2<f32>) -> StructureTaps {
    let q = structure_texels(level, u);
    let t00 = textureLoad(material_detail, q.x0y0.xy, g, level).xyz;
    let t10 = textureLoad(material_detail, q.x0y0.zy, g, level).xyz;
    let t01 = textureLoad(material_detail, q.x0y0.xw, g, level).xyz;
    let t11 = textureLoad(material_detail, q.x0y0.zw, g, level).xyz;
    return structure_bilinear(q, t00, t10, t01, t11);
}

// The layer at p for a footprint of `footprint` exemplar pixels (0: the level of detail the groups
// were written with, `structure.lod`), with its gradient per exemplar pixel.
fn material_structure(p: vec2<f32>, footprint: f32) -> MaterialStructure {
    var out: MaterialStructure;
    model.structure = groups[0].structure;
    let al = structure_lod(footprint);
    let alpha = al.x;
    let lod = al.y;
    if (!(alpha > 0.0)) {
        return out;
    }
    let tri = structure_triangle(p);
    let b = structure_blend(tri);
    let level = i32(floor(lod));
    let t = lod - f32(level);
    for (var n = 0u; n < 3u; n++) {
        if (b.k[n] != 0.0) {
            let v = tri.v[n];
            let pt = structure_patch(v);
            let u = structure_flip(p - structure_centre(v), pt.z) + vec2<f32>(pt.xy);
            let jx = structure_flip(vec2<f32>(1.0, 0.0), pt.z);
            let jy = structure_flip(vec2<f32>(0.0, 1.0), pt.z);
            for (var g = 0u; g < MATERIAL_GROUPS; g++) {
                var x = material_structure_taps(g, level, u);
                if (t > 0.0) {
                    let x2 = material_structure_taps(g, level + 1, u);
                    x = StructureTaps(mix(x.value, x2.value, t), mix(x.du, x2.du, t), mix(x.dv, x2.dv, t));
                }
                let value = alpha * (b.k[n] * x.value);
                let dx = alpha * (b.dk[n].x * x.value + b.k[n] * (x.du * jx.x + x.dv * jx.y));
                let dy = alpha * (b.dk[n].y * x.value + b.k[n] * (x.du * jy.x + x.dv * jy.y));
                for (var c = 0u; c < groups[g].info.x; c++) {
                    let r = 3u * g + c;
                    out.z[r] += value[c];
                    out.zx[r] += dx[c];
                    out.zy[r] += dy[c];
                }
            }
        }
    }
    return out;
}
