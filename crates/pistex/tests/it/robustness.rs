//! Random valid models at random coordinates (huge, negative, subnormal): evaluation is always
//! finite (docs/RELIABILITY.md, "Fuzzing").

use pistex::noise::{NoiseKind, Tiling};
use pistex::{Channel, Model, SolidOptions, Texture, Transfer};
use proptest::prelude::*;

/// Weights from the corners of the valid range: zero, subnormal, tiny, ordinary, the 1e6 maximum.
fn weight() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(0.0f32),
        Just(1.0e-40f32),
        1.0e-12f32..1.0e-3,
        0.0f32..50.0,
        Just(1.0e6f32),
    ]
}

fn transfer() -> impl Strategy<Value = Transfer> {
    prop_oneof![
        (-1.0e6f32..1.0e6).prop_map(|mean| Transfer::Gaussian { mean }),
        prop::collection::vec(
            prop_oneof![-1.0e6f32..1.0e6, -1.0f32..1.0, Just(0.0f32)],
            2..=64
        )
        .prop_map(|mut q| {
            q.sort_by(f32::total_cmp);
            Transfer::Quantiles(q)
        }),
    ]
}

fn channel(axis: [f32; 3]) -> impl Strategy<Value = Channel> {
    (
        prop::collection::vec(weight(), 1..=16),
        transfer(),
        // σ from the valid range, and one far too small for most weights (the loader refuses it).
        prop_oneof![
            6 => Just(None),
            1 => Just(Some(1.0e-300f64)),
            4 => (1.0e-3f64..1.0e6).prop_map(Some)
        ],
        proptest::option::of((-10.0f32..10.0, 0.0f32..10.0).prop_map(|(lo, w)| [lo, lo + w])),
    )
        .prop_map(move |(weights, transfer, sigma, range)| Channel {
            axis: axis.to_vec(),
            // Stored solid weights on half of the channels (the others refit).
            weights_3d: (weights.len() % 2 == 0).then(|| weights.iter().map(|w| 0.8 * w).collect()),
            weights,
            transfer,
            sigma,
            range,
        })
}

/// An orthonormal RGB basis from two angles.
fn basis(a: f32, b: f32) -> [[f32; 3]; 3] {
    let r = nalgebra::Rotation3::from_euler_angles(a, b, a * 0.7 - b);
    let m = r.matrix();
    [0, 1, 2].map(|c| [m[(0, c)], m[(1, c)], m[(2, c)]])
}

fn model() -> impl Strategy<Value = Model> {
    let grey = channel([0.577_350_26; 3]).prop_map(|c| vec![c]);
    let colour = (-3.0f32..3.0, -3.0f32..3.0).prop_flat_map(|(a, b)| {
        let [x, y, z] = basis(a, b);
        (channel(x), channel(y), channel(z)).prop_map(|(p, q, r)| vec![p, q, r])
    });
    (
        any::<u64>(),
        prop::sample::select(vec![8u32, 16, 32]),
        prop::sample::select(vec![8u32, 16]),
        (
            prop_oneof![Just(Tiling::Periodic), Just(Tiling::Blend)],
            prop_oneof![Just(NoiseKind::CookDeRose), Just(NoiseKind::Isotropic)],
        ),
        prop_oneof![grey, colour],
        proptest::option::of(
            (-2.0f32..1.0, 0.0f32..3.0).prop_map(|(lo, w)| [[lo; 3], [lo + w; 3]]),
        ),
        prop_oneof![
            Just(None),
            Just(Some(SolidOptions::DEFAULT)),
            Just(Some(SolidOptions {
                phase_gain: true,
                tiling: Tiling::Periodic,
                refit: 1,
            })),
        ],
    )
        .prop_map(
            |(seed, tile_size, tile_size_3d, (tiling, noise), channels, rgb_range, solid)| {
                let mut m = Model::noise(seed, tile_size, tiling, vec![1.0]);
                m.noise = noise;
                m.tile_size_3d = tile_size_3d;
                m.channels = channels;
                m.rgb_range = rgb_range;
                m.solid = solid;
                m
            },
        )
}

/// Any finite `f32`, with subnormals, zeros and the largest magnitudes drawn often.
fn coordinate() -> impl Strategy<Value = f32> {
    prop_oneof![
        proptest::num::f32::NORMAL | proptest::num::f32::SUBNORMAL | proptest::num::f32::ZERO,
        Just(f32::MAX),
        Just(-f32::MAX),
        Just(f32::MIN_POSITIVE),
        -1.0e9f32..1.0e9,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]
    #[test]
    fn random_models_evaluate_to_finite_colours_inside_their_range(
        m in model(),
        p in [coordinate(), coordinate(), coordinate()],
        footprint in prop_oneof![Just(0.0f32), 0.0f32..4.0, 1.0f32..1.0e7],
    ) {
        let t = Texture::from_model(m);
        // Only a σ too small for the weights may be refused; anything else the generator makes
        // is valid.
        if let Err(e) = &t {
            prop_assert!(e.to_string().contains("sigma"), "unexpected refusal: {}", e);
        }
        prop_assume!(t.is_ok());
        let t = t.expect("valid");
        // Finite, and inside the colour clamp when the model has one.
        let range = t.model().rgb_range;
        let finite = |v: [f32; 3]| {
            v.iter().all(|c| c.is_finite())
                && range.is_none_or(|[lo, hi]| (0..3).all(|k| (lo[k]..=hi[k]).contains(&v[k])))
        };
        let a = t.eval([p[0], p[1]]);
        prop_assert!(finite(a), "eval {:?} at {:?}", a, p);
        let f = t.eval_filtered([p[0], p[1]], footprint);
        prop_assert!(finite(f), "eval_filtered {:?} at {:?}, footprint {}", f, p, footprint);
        let s = t.eval_3d(p);
        prop_assert!(finite(s), "eval_3d {:?} at {:?}", s, p);
        let filtered = t.filtered(footprint.max(1.0));
        let g = filtered.eval([p[1], p[0]]);
        prop_assert!(finite(g), "filtered eval {:?} at {:?}", g, p);
    }
}
