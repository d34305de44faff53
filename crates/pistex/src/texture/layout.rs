//! The model as the shaders read it: the `Model` struct of `shader/pistex.wgsl`, as 32-bit words.

use super::{Output, Texture};
use crate::histogram::Z_MAX;
use crate::noise::Tiling;

/// `vec4` slots of one channel: axis, curve, tails, kind, 4 + 4 gains, 16 + 16 offsets, 63 cubics.
pub(super) const CHANNEL_VEC4S: usize = 4 + 4 + 4 + 16 + 16 + 63;
/// Words of the whole `Model` struct (`info`, `flags`, three channels).
pub const MODEL_WORDS: usize = 4 * (2 + 3 * CHANNEL_VEC4S);
/// Bands and transfer intervals the shader layout holds.
pub const SHADER_MAX_BANDS: usize = 16;
/// Transfer intervals (quantiles − 1) the shader layout holds.
pub const SHADER_MAX_INTERVALS: usize = 63;

impl Texture {
    /// The model in the layout of the WGSL `Model` struct (every member a `vec4` or an array of
    /// them, so the uniform and storage layouts agree): [`MODEL_WORDS`] words, floats as their bits.
    /// Builds the 3D tile if needed (its gains are part of the layout).
    #[must_use]
    pub fn shader_words(&self) -> Vec<u32> {
        let solid = self.solid();
        let mut w = Vec::with_capacity(MODEL_WORDS);
        let f = |v: f32| v.to_bits();
        w.extend([
            self.channels.len() as u32,
            self.bands as u32,
            self.model.tile_size,
            self.model.tile_size_3d,
        ]);
        w.extend([u32::from(self.model.tiling == Tiling::Blend), 0, 0, 0]);
        for c in 0..3 {
            let start = w.len();
            if let Some(ch) = self.channels.get(c) {
                let axis = self.model.channels[c].axis;
                w.extend([f(axis[0]), f(axis[1]), f(axis[2]), 0]);
                let (curve, tails, kind, cubics): ([f32; 4], [f32; 4], u32, &[[f32; 4]]) =
                    match &ch.output {
                        Output::Curve(t) => {
                            let v = t.values();
                            let m = t.slopes();
                            let k = v.len();
                            (
                                [-Z_MAX, 1.0 / t.step(), t.step(), (k - 1) as f32],
                                [v[0], m[0], v[k - 1], m[k - 1]],
                                0,
                                t.cubics(),
                            )
                        }
                        Output::Gaussian(mean) => ([0.0; 4], [*mean, 0.0, 0.0, 0.0], 1, &[]),
                    };
                w.extend(curve.map(f));
                w.extend(tails.map(f));
                w.extend([kind, ch.gains.len() as u32, 0, 0]);
                for gains in [&ch.gains, &solid.gains[c]] {
                    w.extend(
                        (0..SHADER_MAX_BANDS).map(|i| f(gains.get(i).copied().unwrap_or(0.0))),
                    );
                }
                for i in 0..SHADER_MAX_BANDS {
                    let o = ch.off.get(i).copied().unwrap_or([0; 2]);
                    let key = ch.key.get(i).copied().unwrap_or(0);
                    w.extend([o[0], o[1], key, 0]);
                }
                for i in 0..SHADER_MAX_BANDS {
                    let o = solid.off[c].get(i).copied().unwrap_or([0; 3]);
                    w.extend([o[0], o[1], o[2], 0]);
                }
                for j in 0..SHADER_MAX_INTERVALS {
                    w.extend(cubics.get(j).copied().unwrap_or([0.0; 4]).map(f));
                }
            }
            w.resize(start + 4 * CHANNEL_VEC4S, 0);
        }
        debug_assert_eq!(w.len(), MODEL_WORDS, "layout size");
        w
    }
}
