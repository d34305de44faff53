//! The solid texture's data: its 3D tile, gains and offsets (docs/METHOD.md §10).

use std::borrow::Cow;
use std::sync::Arc;

use super::{SolidSource, Texture};
use crate::measure::{SolidNoise, solid_gains};
use crate::model::SolidOptions;
use crate::noise::{
    DEFAULT_SEED, DEFAULT_TILE_SIZE_3D, Dims, NoiseKind, Tile, Tiling, band_offsets,
};

/// σ_N² of the 3D tiles of [`crate::AnalysisParams::DEFAULT_SEED`] and
/// [`crate::AnalysisParams::DEFAULT_TILE_SIZE_3D`], of both kinds, as `f64` bits: all that the solid refit
/// of a default model needs of its 3D tile, so that writing its `weights_3d` does not build the
/// tile (docs/METHOD.md §10.1). Test `shipped_tile_variances_are_the_tiles`.
const SHIPPED_VARIANCES_3D: [(NoiseKind, u64); 2] = [
    (NoiseKind::Isotropic, 0x3fae_1650_a30e_d908),
    (NoiseKind::CookDeRose, 0x3fc9_2a38_e236_5c6b),
];

/// The shipped σ_N² of the 3D tile `(seed, size, kind)`, if there is one.
fn shipped_variance_3d(seed: u64, size: u32, kind: NoiseKind) -> Option<f64> {
    if seed != DEFAULT_SEED || size != DEFAULT_TILE_SIZE_3D {
        return None;
    }
    SHIPPED_VARIANCES_3D
        .iter()
        .find(|(k, _)| *k == kind)
        .map(|&(_, bits)| f64::from_bits(bits))
}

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
            let options = self.solid_options();
            let phase_gain = options.phase_gain;
            let noise = self.solid_noise(tile.size(), tile.variance());
            let phase = phase_gain.then(|| {
                let k = tile.phase_coefficients();
                std::array::from_fn(|i| k.get(i).copied().unwrap_or(0.0) as f32)
            });
            let gains = self.gains_3d(&noise);
            let offsets: Vec<Vec<_>> = self
                .channels
                .iter()
                .enumerate()
                .map(|(c, ch)| {
                    (0..ch.gains.len())
                        .map(|i| {
                            band_offsets(
                                m.seed,
                                self.channel_base + c,
                                i,
                                m.tile_size,
                                m.tile_size_3d,
                            )
                        })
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

    /// The model's solid options; models written before `SolidOptions` have neither phase gains
    /// nor blended 3D bands.
    fn solid_options(&self) -> SolidOptions {
        self.model.solid.unwrap_or(SolidOptions {
            phase_gain: false,
            tiling: Tiling::Periodic,
            refit: 1,
        })
    }

    /// The noise the solid's gains are refitted for, with a 3D tile of edge `size_3d` and
    /// variance `sigma2_3d`.
    fn solid_noise(&self, size_3d: u32, sigma2_3d: f64) -> SolidNoise {
        let m = &self.model;
        let options = self.solid_options();
        SolidNoise {
            tile_size: m.tile_size,
            tiling: m.tiling,
            kind: m.noise,
            tile_size_3d: size_3d,
            sigma2_2d: self.tile.variance(),
            sigma2_3d,
            phase_gain: options.phase_gain,
            tiling_3d: options.tiling,
            legacy: m.solid.is_none(),
            refit: options.refit,
        }
    }

    /// Per channel, the solid's gains: stored, or refitted for `noise`.
    fn gains_3d(&self, noise: &SolidNoise) -> Vec<Vec<f32>> {
        self.solid_basis
            .iter()
            .map(|source| match source {
                SolidSource::Stored(g3) => g3.clone(),
                SolidSource::Refit(g2) => solid_gains(g2, noise)
                    .unwrap_or_else(|_| g2.iter().map(|&g| noise.plain_gain(g)).collect()),
            })
            .collect()
    }

    /// [`Self::solid_gains`], without building the solid texture where it is not built yet and
    /// the 3D tile's variance is shipped.
    fn gains_3d_for_file(&self) -> Cow<'_, [Vec<f32>]> {
        let m = &self.model;
        match (
            self.solid.get(),
            shipped_variance_3d(m.seed, m.tile_size_3d, m.noise),
        ) {
            (None, Some(sigma2_3d)) => {
                Cow::Owned(self.gains_3d(&self.solid_noise(m.tile_size_3d, sigma2_3d)))
            }
            _ => Cow::Borrowed(self.solid_gains()),
        }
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
            .zip(self.gains_3d_for_file().iter())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::AnalysisParams;

    /// The shipped variances are those of the tiles, to the bit.
    #[test]
    fn shipped_tile_variances_are_the_tiles() {
        for (kind, bits) in SHIPPED_VARIANCES_3D {
            let tile = Tile::shared(
                AnalysisParams::DEFAULT_SEED,
                AnalysisParams::DEFAULT_TILE_SIZE_3D,
                Dims::Three,
                kind,
            )
            .expect("valid tile");
            assert_eq!(
                tile.variance().to_bits(),
                bits,
                "{kind:?}: {:#x} ({})",
                tile.variance().to_bits(),
                tile.variance()
            );
        }
    }

    /// Writing `weights_3d` without the tile gives the gains the solid texture evaluates.
    #[test]
    fn weights_3d_without_the_tile_are_the_solid_gains() {
        let mut model = crate::Model::noise(
            AnalysisParams::DEFAULT_SEED,
            AnalysisParams::DEFAULT_TILE_SIZE,
            Tiling::Blend,
            vec![0.3, 0.5, 0.2, 0.1],
        );
        model.solid = Some(SolidOptions::DEFAULT);
        model.noise = NoiseKind::Isotropic;
        let written = Texture::from_model(model.clone())
            .expect("model")
            .with_weights_3d();
        let texture = Texture::from_model(model).expect("model");
        let built = texture.solid_gains().to_vec();
        let from_file = texture.with_weights_3d();
        assert_eq!(
            written, from_file,
            "same file before and after building the solid"
        );
        let stored = written.channels[0].weights_3d.clone().expect("written");
        assert_eq!(stored.len(), built[0].len(), "one per band");
    }
}
