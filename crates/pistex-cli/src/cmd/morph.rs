//! `pistex morph A B -t T -o OUT.pistex.json` and `pistex morph A B --frames N -o strip.png`: two
//! photos' models, or two materials with the same maps (a strip shows their albedo).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use pistex::edit::morph;
use pistex::{Frame, Material};

use super::analyze::save_material;
use super::maps::albedo_index;
use crate::input::read_model;
use crate::output::{check_image_path, write_rows};

/// What to make of the two models.
pub(crate) enum Mode {
    /// One model at `t`.
    At(f32),
    /// A strip of `frames` renders of `size`² px from A to B.
    Strip { frames: u32, size: u32 },
}

/// Validated arguments of `morph`.
pub(crate) struct Config {
    pub(crate) a: PathBuf,
    pub(crate) b: PathBuf,
    pub(crate) output: PathBuf,
    pub(crate) mode: Mode,
}

pub(crate) fn run(c: &Config, quiet: bool) -> Result<()> {
    let (a, b) = (read_model(&c.a)?, read_model(&c.b)?);
    let at = |t: f32| {
        morph(&a, &b, t)
            .and_then(Material::from_model)
            .with_context(|| format!("cannot morph {} into {}", c.a.display(), c.b.display()))
    };
    match c.mode {
        Mode::At(t) => save_material(&at(t)?, &c.output),
        Mode::Strip { frames, size } => {
            check_image_path(&c.output)?;
            if !(2..=64).contains(&frames) {
                bail!("--frames {frames} is outside 2..=64");
            }
            let textures: Vec<Material> = (0..frames)
                .map(|k| at(k as f32 / (frames - 1) as f32))
                .collect::<Result<_>>()?;
            let strip = Strip { textures, size };
            write_rows(
                &strip.rows(),
                [size * frames, size],
                &c.output,
                "morph",
                quiet,
            )?;
            Ok(())
        }
    }
}

/// Frames side by side, each texture (a material's albedo) in its own `size`-wide column of the
/// strip.
struct Strip {
    textures: Vec<Material>,
    size: u32,
}

impl Strip {
    fn rows(&self) -> impl Fn(u32, &mut [[f32; 3]]) -> pistex::Result<()> + Sync + '_ {
        move |first, out| {
            let w = self.size as usize;
            let width = w * self.textures.len();
            let rows = out.len() / width;
            for (k, t) in self.textures.iter().enumerate() {
                let n = t.outputs();
                let m = t.map_outputs(albedo_index(t));
                let mut tmp = vec![0.0f32; w * rows * n];
                t.render_rows(&Frame::new(self.size, self.size), first, &mut tmp)?;
                for r in 0..rows {
                    for x in 0..w {
                        let px = &tmp[(r * w + x) * n..(r * w + x + 1) * n];
                        out[r * width + k * w + x] = if m.len() == 1 {
                            [px[m.start]; 3]
                        } else {
                            [px[m.start], px[m.start + 1], px[m.start + 2]]
                        };
                    }
                }
            }
            Ok(())
        }
    }
}
