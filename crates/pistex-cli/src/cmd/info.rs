//! `pistex info TEXTURE.pistex.json`

use std::path::PathBuf;

use std::io::Write as _;

use anyhow::{Context, Result};
use pistex::Transfer;

/// Validated arguments of `info`.
pub(crate) struct Config {
    pub(crate) texture: PathBuf,
}

/// `info`: the model file's noise, channels, direction and parameter count on stdout (a
/// material's its maps too).
pub(crate) fn run(c: &Config) -> Result<()> {
    let model = crate::input::read_model(&c.texture)?;
    if let Some(maps) = &model.maps {
        return material(c, &model, maps);
    }
    let texture = pistex::Texture::from_model(model)
        .with_context(|| format!("failed to read model {}", c.texture.display()))?;
    let mut out = std::io::stdout().lock();
    let m = texture.model();
    let sigma2 = texture.noise_variance();
    header(&mut out, c, m, "")?;
    writeln!(
        out,
        "noise      {} (format {}), seed {}, 2D tile {}² ({}), 3D tile {}³, noise variance (σ_N²) {sigma2:.4}",
        m.noise,
        m.format,
        m.seed,
        m.tile_size,
        tiling(m.tiling),
        m.tile_size_3d
    )?;
    writeln!(
        out,
        "channels   {} ({})",
        m.channels.len(),
        if m.channels.len() == 1 {
            "grey"
        } else {
            "PCA colour"
        }
    )?;
    for (i, ch) in m.channels.iter().enumerate() {
        write_channel(&mut out, i, ch, sigma2)?;
    }
    write_direction(&mut out, m)?;
    if let Some(layer) = &m.structure {
        let [w, h] = layer.size();
        let p = layer.placement();
        writeln!(
            out,
            "structure layer  {w}x{h} px of the photo's detail ({} kB), {} mip levels, patches of {:.1} px, weight exponent {}, fading out between footprints 2^{:.2} and 2^{:.2} px",
            layer.encoded_len() / 1000,
            p.levels,
            p.edge,
            p.sharpness,
            p.fade[0],
            p.fade[1]
        )?;
    }
    writeln!(
        out,
        "parameters {} numbers (+ seed and sizes)",
        m.parameter_count()
    )?;
    Ok(())
}

/// The lines of channel `i` of a photo's model (`sigma2`: the noise's `σ_N²`): its axis, bands and
/// σ_M, weights and transfer.
fn write_channel(
    out: &mut impl std::io::Write,
    i: usize,
    ch: &pistex::Channel,
    sigma2: f64,
) -> Result<()> {
    let sigma_m: f64 = (sigma2
        * ch.weights
            .iter()
            .map(|&w| f64::from(w).powi(2))
            .sum::<f64>())
    .sqrt();
    writeln!(
        out,
        "channel {i}  axis [{:.4}, {:.4}, {:.4}], {} bands, spread of the summed bands (σ_M) {sigma_m:.4}",
        ch.axis[0],
        ch.axis[1],
        ch.axis[2],
        ch.weights.len()
    )?;
    let w: Vec<String> = ch.weights.iter().map(|w| format!("{w:.4}")).collect();
    writeln!(out, "  weights    {}", w.join(" "))?;
    match &ch.transfer {
        Transfer::Quantiles(q) => {
            let q: Vec<String> = q.iter().map(|v| format!("{v:.4}")).collect();
            writeln!(out, "  quantiles  {}", q.join(" "))?;
        }
        Transfer::Gaussian { mean } => writeln!(out, "  gaussian   mean {mean:.4}")?,
    }
    Ok(())
}

/// The line of the model's direction: its angle, strength and harmonics, or isotropic.
fn write_direction(out: &mut impl std::io::Write, m: &pistex::Model) -> Result<()> {
    match (&m.anisotropy, m.direction()) {
        (Some(a), Some((deg, db))) => {
            let per_band: Vec<String> = (0..m.bands())
                .map(|i| (a.band(i).len() / 2).to_string())
                .collect();
            writeln!(
                out,
                "direction  {deg:.1}° (streaks, from +x towards +y), {db:.1} dB max/min; harmonics per band {}; {} numbers",
                per_band.join(" "),
                a.parameter_count()
            )?;
        }
        _ => writeln!(out, "direction  isotropic (no angular profile)")?,
    }
    Ok(())
}

/// The first lines of `info`: the file, its format (and `kind`), the example's size.
fn header(out: &mut impl std::io::Write, c: &Config, m: &pistex::Model, kind: &str) -> Result<()> {
    writeln!(
        out,
        "model      {} (format {}{kind})",
        c.texture.display(),
        m.format
    )?;
    writeln!(
        out,
        "example    {}x{} px",
        m.example_size[0], m.example_size[1]
    )?;
    Ok(())
}

/// `info` of a material's model: its maps, channels and normal fit.
fn material(c: &Config, m: &pistex::Model, maps: &[pistex::MapInfo]) -> Result<()> {
    let mut out = std::io::stdout().lock();
    header(&mut out, c, m, ", material")?;
    writeln!(
        out,
        "noise      {}, seed {}, 2D tile {}² ({}), {} bands",
        m.noise,
        m.seed,
        m.tile_size,
        tiling(m.tiling),
        m.bands()
    )?;
    for map in maps {
        writeln!(
            out,
            "map        {} ({} channel{}), range {:?} to {:?}",
            map.name,
            map.channels,
            if map.channels == 1 { "" } else { "s" },
            map.range[0],
            map.range[1]
        )?;
    }
    writeln!(
        out,
        "channels   {} (PCA over every map's channels{})",
        m.channels.len(),
        if m.band_coherence.is_some() {
            ", band coherence"
        } else {
            ""
        }
    )?;
    if let Some(n) = &m.normal_map {
        writeln!(
            out,
            "normal     fitted: strength {:.2}, {}, r = {:.2}",
            n.strength,
            match n.convention {
                pistex::NormalConvention::OpenGl => "OpenGL",
                pistex::NormalConvention::DirectX => "DirectX",
            },
            n.correlation
        )?;
    }
    writeln!(out, "parameters {}", m.parameter_count())?;
    Ok(())
}

/// How the 2D tile covers the plane, as `--tiling` names it (`blend`: blended).
fn tiling(t: pistex::noise::Tiling) -> &'static str {
    match t {
        pistex::noise::Tiling::Periodic => "periodic",
        pistex::noise::Tiling::Blend => "blended",
    }
}
