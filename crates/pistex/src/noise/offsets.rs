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

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/FORMAT.md §4, step by step from the generator's definition.
    #[test]
    fn offsets_follow_the_documented_stream() {
        let seed = 0x5EED_u64;
        for (channel, band) in [(0, 0), (0, 3), (2, 1), (1, 7)] {
            let (n2, n3) = (128, 32);
            let got = band_offsets(seed, channel, band, n2, n3);
            let stream = 0x1000 + 64 * channel as u64 + band as u64;
            let mut rng = SplitMix64::new(seed, stream);
            let mut draw = |n: u32| ((rng.next_f64() * f64::from(n)) as u32).min(n - 1);
            let tile_2d = [draw(n2), draw(n2)];
            let tile_3d = [draw(n3), draw(n3), draw(n3)];
            let salt = (rng.next_u64() / (1u64 << 32)) as u32;
            assert_eq!(
                got.tile_2d, tile_2d,
                "2D offsets of channel {channel}, band {band}"
            );
            assert_eq!(
                got.tile_3d, tile_3d,
                "3D offsets of channel {channel}, band {band}"
            );
            assert_eq!(
                got.key,
                hash32(salt),
                "key of channel {channel}, band {band}"
            );
        }
    }
}
