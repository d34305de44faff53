//! Material map sets beside their procedural materials (docs/QUALITY.md, "Materials"):
//! `cargo run --release -p pistex --example 06_material -- OUT.png SIZE SET_DIR…`.
//!
//! A set folder holds `albedo.png` and grey maps (`height.png`, `gloss.png`, …); `normal.png`, if
//! there is one, is not analysed but fitted to the height map ([`pistex::fit_normal_map`]) and
//! shown beside the normal map the material renders from its analytic height gradient. Prints
//! one table row per set (band error and W1 per map, the largest cross-map correlation error,
//! the normal map's fit) and writes one picture row per set: albedo, height, normal and the
//! material lit from the upper left, each as photo | render, `SIZE` px square.

use pistex::{AnalysisParams, Example, Frame, MapExample, Material, NormalConvention};

/// White gap between panels, px.
const GAP: u32 = 8;
/// Light direction of the lit panels (towards the light; x right, y up, z out of the picture).
const LIGHT: [f32; 3] = [-0.5, 0.5, std::f32::consts::FRAC_1_SQRT_2];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    const USAGE: &str = "usage: 06_material OUT.png SIZE SET_DIR...";
    let mut args = std::env::args().skip(1);
    let out = args.next().ok_or(USAGE)?;
    let size: u32 = args.next().ok_or(USAGE)?.parse()?;
    let sets: Vec<String> = args.collect();
    if sets.is_empty() {
        return Err(USAGE.into());
    }
    let rows = sets.len() as u32;
    let panels = 8;
    let mut sheet = image::RgbImage::from_pixel(
        panels * size + (panels - 1) * GAP,
        rows * size + (rows - 1) * GAP,
        image::Rgb([255, 255, 255]),
    );
    println!(
        "| set | maps | band error dB per map | W1 per map (0–255) | max cross-map |Δr| | normal fit: strength, convention, r |"
    );
    println!("|---|---|---|---|---|---|");
    for (row, dir) in sets.iter().enumerate() {
        let dir = std::path::Path::new(dir);
        let mut names: Vec<String> = std::fs::read_dir(dir)?
            .filter_map(|e| e.ok())
            .filter_map(|e| e.file_name().into_string().ok())
            .filter_map(|n| n.strip_suffix(".png").map(str::to_owned))
            .filter(|n| n != "albedo" && n != "normal")
            .collect();
        names.sort();
        names.insert(0, "albedo".into());
        let maps: Vec<MapExample> = names
            .iter()
            .map(|n| {
                Ok(MapExample::new(
                    n.clone(),
                    Example::open(dir.join(format!("{n}.png")))?,
                ))
            })
            .collect::<pistex::Result<_>>()?;
        // The Gaussian material, as docs/QUALITY.md "Materials: map sets" tabulates it.
        let params = AnalysisParams::default().with_structure(pistex::StructureMode::Off);
        let material = pistex::analyze_maps(&maps, &params)?;
        let (w, h) = (maps[0].example.width(), maps[0].example.height());
        // Far from the frame the analysis renders to correct the coherence: an unseen realisation.
        let frame = Frame::new(2 * w, 2 * h).with_origin([20_000.0, -30_000.0]);
        let render = material.render(&frame)?;
        let report =
            pistex::measure::compare_maps(&maps, material.maps(), &render, [2 * w, 2 * h])?;
        if std::env::var_os("PISTEX_MATRICES").is_some() {
            eprintln!(
                "{}: photo r {:.3?}",
                dir.display(),
                report.correlation_photo
            );
            eprintln!(
                "{}: render r {:.3?}",
                dir.display(),
                report.correlation_candidate
            );
        }
        let normal_photo = Example::open(dir.join("normal.png")).ok();
        let height = material.map_index("height").map(|m| &maps[m].example);
        let fit = match (height, &normal_photo) {
            (Some(hm), Some(nm)) => Some(pistex::fit_normal_map(hm, nm)?),
            _ => None,
        };
        let band: Vec<String> = report
            .maps
            .iter()
            .map(|(n, c)| format!("{n} {:.2}", c.mean_band_error_db))
            .collect();
        let w1: Vec<String> = report
            .maps
            .iter()
            .map(|(n, c)| format!("{n} {:.2}", c.mean_wasserstein))
            .collect();
        println!(
            "| {} | {} | {} | {} | {:.3} | {} |",
            dir.file_name().and_then(|n| n.to_str()).unwrap_or("?"),
            names.join(", "),
            band.join("; "),
            w1.join("; "),
            report.correlation_error,
            fit.map_or("–".into(), |f| format!(
                "{:.1}, {:?}, {:.2}",
                f.strength, f.convention, f.correlation
            )),
        );
        let (strength, convention) = fit.map_or((8.0, NormalConvention::OpenGl), |f| {
            (f.strength, f.convention)
        });
        panel_row(
            &mut sheet,
            row as u32,
            size,
            &maps,
            &material,
            normal_photo.as_ref(),
            (strength, convention),
        )?;
    }
    sheet.save(&out)?;
    Ok(())
}

/// One row of the sheet: albedo, height, normal, lit, each photo | render.
fn panel_row(
    sheet: &mut image::RgbImage,
    row: u32,
    size: u32,
    maps: &[MapExample],
    material: &Material,
    normal_photo: Option<&Example>,
    (strength, convention): (f32, NormalConvention),
) -> pistex::Result<()> {
    let frame = Frame::new(size, size);
    let n = material.outputs();
    let render = material.render(&frame)?;
    let weights = material.height_weights();
    let mut normals = vec![[0.0f32; 3]; (size * size) as usize];
    material.render_normal_rows(&frame, 0, (&weights, strength, convention), &mut normals)?;
    let albedo = &maps[0].example;
    let (w, h) = (albedo.width(), albedo.height());
    let photo_px = |ex: &Example, x: u32, y: u32| ex.pixels()[((y % h) * w + x % w) as usize];
    let hm = material.map_index("height");
    let green_sign = if convention == NormalConvention::OpenGl {
        1.0
    } else {
        -1.0
    };
    let lit = |albedo: [f32; 3], nrm: [f32; 3]| {
        // The light's y is up; a DirectX map's green is down.
        let d = (nrm[0] * LIGHT[0] + green_sign * nrm[1] * LIGHT[1] + nrm[2] * LIGHT[2]).max(0.0);
        albedo.map(|c| c * (0.15 + 0.85 * d))
    };
    let decode = |c: [f32; 3]| c.map(|v| 2.0 * v - 1.0);
    let encode = |c: [f32; 3]| c.map(|v| 0.5 * (v + 1.0));
    for y in 0..size {
        for x in 0..size {
            let i = (y * size + x) as usize;
            let out = &render[i * n..(i + 1) * n];
            let ra = [out[0], out[1], out[2]];
            let pa = photo_px(albedo, x, y);
            let (ph, rh) = match hm {
                Some(m) => {
                    let r = material.map_outputs(m);
                    ([photo_px(&maps[m].example, x, y)[0]; 3], [out[r.start]; 3])
                }
                None => ([0.5; 3], [0.5; 3]),
            };
            let pn = normal_photo.map_or([0.5, 0.5, 1.0], |nm| photo_px(nm, x, y));
            let rn = encode(normals[i]);
            let cells = [
                pa,
                ra,
                ph,
                rh,
                pn,
                rn,
                lit(pa, decode(pn)),
                lit(ra, normals[i]),
            ];
            for (p, c) in cells.iter().enumerate() {
                let q = c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8);
                sheet.put_pixel(
                    p as u32 * (size + GAP) + x,
                    row * (size + GAP) + y,
                    image::Rgb(q),
                );
            }
        }
    }
    Ok(())
}
