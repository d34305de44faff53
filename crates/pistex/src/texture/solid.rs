//! The solid texture's data: its 3D tile, gains and offsets (docs/METHOD.md §10).

use std::sync::Arc;

use super::{SolidSource, Texture};
use crate::measure::{SolidNoise, solid_gains};
use crate::model::SolidOptions;
use crate::noise::{Dims, Tile, Tiling, band_offsets};

/// What [`Texture::eval_3d`] reads, built on first use.
#[derive(Debug)]
pub(super) struct Solid {
    pub(super) tile: Arc<Tile>,
    /// Per channel, per band: gain on the 3D tile (refitted for slices, [`solid_gains`]).
    pub(super) gains: Vec<Vec<f32>>,
    /// Per channel, per band: integer 3D tile offset.
    pub(super) off: Vec<Vec<[u32; 3]>>,
    /// Per channel, per band: the blending key (`hash32` of the band's salt).
    pub(super) key: Vec<Vec<u32>>,
    /// Tiling of the 3D bands.
    pub(super) tiling: Tiling,
    /// Per band: whether any channel gives it a non-zero 3D gain (the others are skipped).
    pub(super) active: Vec<bool>,
    /// The tile's phase coefficients when bands are divided by their variance at the sampling
    /// phase ([`crate::SolidOptions::phase_gain`]).
    pub(super) phase: Option<[f32; 8]>,
}

impl Texture {
    /// The solid texture's data, built on first use.
    pub(super) fn solid(&self) -> &Solid {
        self.solid.get_or_init(|| {
            let m = &self.model;
            // A validated model's 3D tile edge is always accepted: the fallback is never taken.
            let tile = Tile::shared(m.seed, m.tile_size_3d, Dims::Three, m.noise)
                .unwrap_or_else(|_| Arc::clone(&self.tile));
            let options = m.solid.unwrap_or(SolidOptions {
                phase_gain: false,
                tiling: Tiling::Periodic,
            });
            let phase_gain = options.phase_gain;
            let noise = SolidNoise {
                tile_size: m.tile_size,
                tiling: m.tiling,
                kind: m.noise,
                tile_size_3d: tile.size(),
                sigma2_2d: self.tile.variance(),
                sigma2_3d: tile.variance(),
                phase_gain,
                tiling_3d: options.tiling,
                legacy: m.solid.is_none(),
            };
            let phase = phase_gain.then(|| {
                let k = tile.phase_coefficients();
                std::array::from_fn(|i| k.get(i).copied().unwrap_or(0.0) as f32)
            });
            let gains: Vec<Vec<f32>> = self
                .solid_basis
                .iter()
                .map(|source| match source {
                    SolidSource::Stored(g3) => g3.clone(),
                    SolidSource::Refit(g2) => solid_gains(g2, &noise)
                        .unwrap_or_else(|_| g2.iter().map(|&g| noise.plain_gain(g)).collect()),
                })
                .collect();
            let offsets: Vec<Vec<_>> = self
                .channels
                .iter()
                .enumerate()
                .map(|(c, ch)| {
                    (0..ch.gains.len())
                        .map(|i| band_offsets(m.seed, c, i, m.tile_size, m.tile_size_3d))
                        .collect()
                })
                .collect();
            let off = offsets
                .iter()
                .map(|o| o.iter().map(|o| o.tile_3d).collect())
                .collect();
            let key = offsets
                .iter()
                .map(|o| o.iter().map(|o| o.key).collect())
                .collect();
            let bands = self
                .solid_basis
                .iter()
                .map(SolidSource::len)
                .max()
                .unwrap_or(0);
            let active = (0..bands)
                .map(|i| gains.iter().any(|g| g.get(i).is_some_and(|&v| v != 0.0)))
                .collect();
            Solid {
                tile,
                gains,
                off,
                key,
                tiling: options.tiling,
                active,
                phase,
            }
        })
    }

    /// The 3D noise tile (built on first use).
    #[must_use]
    pub fn tile_3d(&self) -> &Tile {
        &self.solid().tile
    }

    /// The gains of the solid texture's bands, per channel (built on first use): the model's
    /// `weights_3d` over σ_M, or the 2D gains refitted so that planar slices have the 2D texture's
    /// octave powers.
    #[must_use]
    pub fn solid_gains(&self) -> &[Vec<f32>] {
        &self.solid().gains
    }

    /// The model with every channel's `weights_3d` filled in (docs/FORMAT.md §7): the solid gains
    /// this texture evaluates, times σ_M, so that another implementation (or a later pistex)
    /// evaluates the same solid texture without refitting. What the command-line tool writes;
    /// costs the refit (seconds) when the model has no `weights_3d` yet.
    #[must_use]
    pub fn with_weights_3d(&self) -> crate::Model {
        let mut model = self.model.clone();
        for ((ch, eval), g3) in model
            .channels
            .iter_mut()
            .zip(&self.channels)
            .zip(self.solid_gains())
        {
            if ch.weights_3d.is_none() {
                let unscale = if eval.scale > 0.0 {
                    1.0 / eval.scale
                } else {
                    0.0
                };
                ch.weights_3d = Some(
                    g3.iter()
                        .map(|&g| (f64::from(g) * unscale) as f32)
                        .collect(),
                );
            }
        }
        model
    }
}
