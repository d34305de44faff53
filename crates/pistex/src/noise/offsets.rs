//! Where each band of each channel reads its tiles: integer offsets and the blending salt, drawn
//! from the model's seed (docs/FORMAT.md §4).

use super::blend::hash32;
use super::rng::{STREAM_OFFSETS, SplitMix64};

/// The integer tile offsets and blending key of one band of one channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BandOffsets {
    /// Offset `o_i` into the 2D tile, per axis, in `0..n2`.
    pub tile_2d: [u32; 2],
    /// Offset into the 3D tile, per axis, in `0..n3`.
    pub tile_3d: [u32; 3],
    /// `hash32(salt)` of the band's blending salt: the key of [`super::corner_offset`].
    pub key: u32,
}

/// The offsets of band `band` of channel `channel` for tiles of edge `n2` (2D) and `n3` (3D):
/// stream `0x1000 + 64·channel + band` of the seed gives, in order, `o_x, o_y` (2D), `o_x, o_y,
/// o_z` (3D), each `next_below(n)`, then the salt, the top 32 bits of one output.
#[must_use]
pub fn band_offsets(seed: u64, channel: usize, band: usize, n2: u32, n3: u32) -> BandOffsets {
    let stream = STREAM_OFFSETS + 64 * channel as u64 + band as u64;
    let mut rng = SplitMix64::new(seed, stream);
    let tile_2d = [rng.next_below(n2), rng.next_below(n2)];
    let tile_3d = [rng.next_below(n3), rng.next_below(n3), rng.next_below(n3)];
    let salt = (rng.next_u64() >> 32) as u32;
    BandOffsets {
        tile_2d,
        tile_3d,
        key: hash32(salt),
    }
}
