//! `pistex morph A B -t T -o OUT.pistex.json` and `pistex morph A B --frames N -o strip.png`

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use pistex::edit::morph;
use pistex::{Frame, Texture};

use super::analyze::save_model;
use crate::input::read_texture;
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
    let (a, b) = (read_texture(&c.a)?, read_texture(&c.b)?);
    let at = |t: f32| {
        morph(a.model(), b.model(), t)
            .and_then(Texture::from_model)
            .with_context(|| format!("cannot morph {} into {}", c.a.display(), c.b.display()))
    };
    match c.mode {
        Mode::At(t) => save_model(&at(t)?, &c.output),
        Mode::Strip { frames, size } => {
            check_image_path(&c.output)?;
            if !(2..=64).contains(&frames) {
                bail!("--frames {frames} is outside 2..=64");
            }
            let textures: Vec<Texture> = (0..frames)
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

/// Frames side by side, each texture in its own `size`-wide column of the strip.
struct Strip {
    textures: Vec<Texture>,
    size: u32,
}

impl Strip {
    fn rows(&self) -> impl Fn(u32, &mut [[f32; 3]]) -> pistex::Result<()> + Sync + '_ {
        move |first, out| {
            let w = self.size as usize;
            let width = w * self.textures.len();
            let rows = out.len() / width;
            let mut tmp = vec![[0.0f32; 3]; w * rows];
            for (k, t) in self.textures.iter().enumerate() {
                t.render_rows(&Frame::new(self.size, self.size), first, &mut tmp)?;
                for r in 0..rows {
                    out[r * width + k * w..r * width + (k + 1) * w]
                        .copy_from_slice(&tmp[r * w..(r + 1) * w]);
                }
            }
            Ok(())
        }
    }
}
