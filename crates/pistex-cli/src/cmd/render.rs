//! `pistex render MODEL.pistex.json -o OUT.png [--map NAME]`: a photo's texture, or one map of a
//! material (its albedo unless `--map` names another).

use anyhow::{Context, Result, bail};
use pistex::{Frame, Material};

use super::maps::{albedo_index, find_map, map_names, read_material};
use crate::output::{Rows, check_image_path, write_render};
use crate::progress::Bar;

pub(crate) use super::{RenderConfig as Config, tileable_period};

/// Renders one image; `render --maps` goes to [`super::maps::run`] instead ([`super::Command::run`]).
pub(crate) fn run(c: &Config, quiet: bool) -> Result<()> {
    check_image_path(&c.output)?;
    let material = read_material(&c.texture)?;
    let map = match &c.map {
        Some(name) => find_map(&material, name).ok_or_else(|| {
            anyhow::anyhow!(
                "--map {name}: {} has no such map (its maps: {})",
                c.texture.display(),
                map_names(&material)
            )
        })?,
        None => albedo_index(&material),
    };
    let [w, h] = c.raster.size_for(material.model().example_size)?;
    if c.tileable && c.gpu {
        bail!("--tileable renders on the CPU; drop --gpu");
    }
    let period = if c.tileable {
        Some(tileable_period(w, h, c.z)?)
    } else {
        None
    };
    let frame = c.frame(w, h)?;
    if c.verbose {
        eprintln!("pistex: render {frame:?}");
    }
    if let Some(texture) = material.as_texture() {
        return render_texture(c, texture, period, &frame, quiet);
    }
    let material = match period {
        Some(p) => material.tileable(p)?,
        None => material,
    };
    render_map(c, &material, map, &frame, quiet)
}

/// Renders a photo's texture (tileable with `period`).
fn render_texture(
    c: &Config,
    texture: &pistex::Texture,
    period: Option<u32>,
    frame: &Frame,
    quiet: bool,
) -> Result<()> {
    let texture = match period {
        Some(p) => texture.tileable(p)?,
        None => texture.clone(),
    };
    let source = if c.gpu {
        let gpu = pistex::gpu::GpuRenderer::new(&texture)
            .map_err(|e| anyhow::anyhow!("{e}; render without --gpu to use the CPU"))?;
        if c.verbose {
            eprintln!("pistex: GPU {}", gpu.adapter());
        }
        Rows::Gpu(Box::new(gpu))
    } else {
        Rows::Cpu(&texture)
    };
    let bar = Bar::new(quiet, "render", u64::from(frame.height));
    write_render(&source, frame, &c.output, c.raster.png, &bar)?;
    bar.finish();
    Ok(())
}

/// Renders map `m` of a material with maps as one image (a grey map as R = G = B): its rows on
/// the CPU as they are written, or the whole frame on the GPU first.
fn render_map(c: &Config, material: &Material, m: usize, frame: &Frame, quiet: bool) -> Result<()> {
    let n = material.outputs();
    let r = material.map_outputs(m);
    let pick = move |px: &[f32]| -> [f32; 3] {
        if r.len() == 1 {
            [px[r.start]; 3]
        } else {
            [px[r.start], px[r.start + 1], px[r.start + 2]]
        }
    };
    let gpu_values = if c.gpu {
        if frame.z.is_some() {
            bail!("a material's solid texture renders on the CPU; drop --gpu");
        }
        super::maps::check_memory([frame.width, frame.height], n)?;
        let gpu = pistex::gpu::GpuMaterial::new(material)
            .map_err(|e| anyhow::anyhow!("{e}; render without --gpu to use the CPU"))?;
        if c.verbose {
            eprintln!("pistex: GPU {}", gpu.adapter());
        }
        Some(gpu.render(frame).context("GPU render failed")?.values)
    } else {
        None
    };
    let w = frame.width as usize;
    let rows = |first: u32, out: &mut [[f32; 3]]| -> pistex::Result<()> {
        if let Some(values) = &gpu_values {
            let start = first as usize * w * n;
            for (o, px) in out.iter_mut().zip(values[start..].chunks_exact(n)) {
                *o = pick(px);
            }
            return Ok(());
        }
        let mut buf = vec![0.0f32; out.len() * n];
        material.render_rows(frame, first, &mut buf)?;
        for (o, px) in out.iter_mut().zip(buf.chunks_exact(n)) {
            *o = pick(px);
        }
        Ok(())
    };
    let bar = Bar::new(quiet, "render", u64::from(frame.height));
    write_render(&Rows::Func(&rows), frame, &c.output, c.raster.png, &bar)?;
    bar.finish();
    Ok(())
}
