//! The solid texture's data: its 3D tile, gains and offsets (docs/METHOD.md §10).

use std::sync::Arc;

use super::Texture;
use crate::measure::{SolidNoise, solid_gains};
use crate::noise::{Dims, Tile, band_offsets};

/// What [`Texture::eval_3d`] reads, built on first use.
#[derive(Debug)]
pub(super) struct Solid {
    pub(super) tile: Arc<Tile>,
    /// Per channel, per band: gain on the 3D tile (refitted for slices, [`solid_gains`]).
    pub(super) gains: Vec<Vec<f32>>,
    /// Per channel, per band: integer 3D tile offset.
    pub(super) off: Vec<Vec<[u32; 3]>>,
}

impl Texture {
    /// The solid texture's data, built on first use.
    pub(super) fn solid(&self) -> &Solid {
        self.solid.get_or_init(|| {
            let m = &self.model;
            // A validated model's 3D tile edge is always accepted: the fallback is never taken.
            let tile = Tile::shared(m.seed, m.tile_size_3d, Dims::Three)
                .unwrap_or_else(|_| Arc::clone(&self.tile));
            let noise = SolidNoise {
                tile_size: m.tile_size,
                tiling: m.tiling,
                tile_size_3d: tile.size(),
                sigma2_2d: self.tile.variance(),
                sigma2_3d: tile.variance(),
            };
            let gains = self
                .channels
                .iter()
                .map(|ch| {
                    solid_gains(&ch.gains, &noise)
                        .unwrap_or_else(|_| ch.gains.iter().map(|&g| noise.plain_gain(g)).collect())
                })
                .collect();
            let off = self
                .channels
                .iter()
                .enumerate()
                .map(|(c, ch)| {
                    (0..ch.gains.len())
                        .map(|i| band_offsets(m.seed, c, i, m.tile_size, m.tile_size_3d).tile_3d)
                        .collect()
                })
                .collect();
            Solid { tile, gains, off }
        })
    }

    /// The 3D noise tile (built on first use).
    #[must_use]
    pub fn tile_3d(&self) -> &Tile {
        &self.solid().tile
    }

    /// The gains of the solid texture's bands, per channel (built on first use): the 2D gains
    /// refitted so that planar slices have the 2D texture's octave powers.
    #[must_use]
    pub fn solid_gains(&self) -> &[Vec<f32>] {
        &self.solid().gains
    }
}
