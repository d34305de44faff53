"""The Python API on the repository's photos: inputs, rendering, evaluation, the model file,
editing, morphing, comparison, shaders, errors and documentation."""

import errno
import inspect
import json
import pickle

import numpy as np
import pytest

import pistex
from conftest import GRAVEL, ROCK, SAND, TEST_SEED, read_png


# --- inputs: an array gives the same model as the file of the same values -----------------------


def test_an_array_gives_the_texture_its_png_gives(gravel):
    pixels = read_png(GRAVEL)  # decoded by Pillow, independently of pistex
    assert pixels.dtype == np.uint8
    from_array = pistex.analyze(pixels, seed=TEST_SEED, structure="off")
    assert from_array.to_json() == gravel.to_json()


def test_uint16_and_float_arrays_follow_the_documented_ranges(gravel):
    """uint16 is value / 65535 and floats are taken as given: 257·v / 65535 and v / 255 are the
    same real number, and every conversion is one correctly rounded division, so the models are
    identical."""
    v = read_png(GRAVEL)
    expected = gravel.to_json()
    as_u16 = v.astype(np.uint16) * np.uint16(257)
    assert pistex.analyze(as_u16, seed=TEST_SEED, structure="off").to_json() == expected
    as_f32 = v.astype(np.float32) / np.float32(255)
    assert pistex.analyze(as_f32, seed=TEST_SEED, structure="off").to_json() == expected
    as_f64 = v.astype(np.float64) / 255.0
    assert pistex.analyze(as_f64, seed=TEST_SEED, structure="off").to_json() == expected
    # Not C-contiguous: a view with negative strides reads in logical order.
    flipped = np.ascontiguousarray(v[::-1, ::-1])[::-1, ::-1]
    assert pistex.analyze(flipped, seed=TEST_SEED, structure="off").to_json() == expected


def test_grey_arrays_give_one_channel_in_every_layout():
    grey = read_png(GRAVEL)[:, :, 0]  # the photo is grey stored as RGB
    rgba = np.stack([grey, grey, grey, np.full_like(grey, 7)], axis=2)
    models = [
        pistex.analyze(a, seed=TEST_SEED, bands=6)
        for a in (grey, grey[:, :, None], np.repeat(grey[:, :, None], 3, axis=2),
                  np.stack([grey, np.full_like(grey, 255)], axis=2), rgba,
                  grey.astype(np.float32) / np.float32(255))
    ]
    assert all(m.channels == 1 for m in models)
    assert len({m.to_json() for m in models}) == 1, "every layout of the same values agrees"
    image = models[0].render(64, 64)
    assert np.array_equal(image[..., 0], image[..., 1]) and np.array_equal(image[..., 1], image[..., 2])


def test_parameters_reach_the_analysis():
    t = pistex.analyze(SAND, seed=3, bands=5, tiling="periodic", noise="cook-derose", harmonics=0)
    assert (t.seed, t.bands, t.is_anisotropic) == (3, 5, False)
    assert "tiling=periodic" in repr(t) and "noise=cook-derose" in repr(t)
    model = json.loads(t.to_json())
    assert model["tiling"] == "periodic" and model["noise"] == "cook-derose"
    paper = pistex.default_params(paper=True)
    assert paper != pistex.default_params()
    assert json.loads(pistex.analyze(SAND, paper=True).to_json())["noise"] == paper["noise"]


def test_the_analyze_docstring_names_every_parameter():
    doc = pistex.analyze.__doc__
    for name in pistex.default_params():
        assert name in doc, f"analyze's docstring does not mention {name}"


# --- rendering and evaluation --------------------------------------------------------------------


def test_render_has_the_photo_statistics(gravel):
    """A 1024² render against the photo through the quality report (photo-sized crops), over
    bands 0–5 as the Rust solid tests do (coarser bands hold a handful of bins per crop). Measured
    over seeds 0x5EED, 1, 2, 3: mean |band error| 0.17–0.37 dB, mean W1 0.34–0.41 (0–255 units),
    covariance error 0.006–0.010, channel means within 0.0011 of the photo's."""
    image = gravel.render(1024, 1024)
    assert image.shape == (1024, 1024, 3) and image.dtype == np.float32
    r = pistex.compare(GRAVEL, image)
    fine = np.abs(r["band_error_db"][:6]).mean()
    assert fine < 0.6, r["band_error_db"]
    assert r["mean_wasserstein"] < 1.0, r["wasserstein"]
    assert r["covariance_error"] < 0.03
    photo = read_png(GRAVEL) / 255.0
    assert np.abs(image.mean(axis=(0, 1)) - photo.mean(axis=(0, 1))).max() < 0.005


def test_render_is_eval_at_pixel_centres(gravel):
    """The raster path against point evaluation at origin + (i + 0.5) / scale (the documented
    frame), to the raster path's rounding (~2 ulp)."""
    for origin, scale, z in [((17.0, -33.5), 1.0, None), ((-313.7, 41.2), 2.5, None),
                              ((5.0, 9.0), 1.0, 12.25)]:
        image = gravel.render(40, 24, origin=origin, scale=scale, z=z, aa=False)
        xs = origin[0] + (np.arange(40) + 0.5) / scale
        ys = origin[1] + (np.arange(24) + 0.5) / scale
        gx, gy = np.meshgrid(xs, ys)
        pts = [gx.ravel(), gy.ravel()] + ([] if z is None else [np.full(gx.size, z)])
        values = gravel.eval(np.stack(pts, axis=1)).reshape(24, 40, 3)
        assert np.allclose(values, image, rtol=0, atol=2e-6), np.abs(values - image).max()


def test_eval_takes_single_points_and_any_numeric_dtype(gravel):
    many = gravel.eval(np.array([[1, 2], [3, 4]], dtype=np.int64))
    assert many.shape == (2, 3) and many.dtype == np.float32
    assert np.array_equal(gravel.eval((3.0, 4.0)), many[1])
    assert gravel.eval([1.0, 2.0, 3.0]).shape == (3,)
    assert gravel.eval(np.empty((0, 2))).shape == (0, 3)


def test_eval_with_gradient_is_eval_and_its_slopes(gravel):
    """Values equal eval exactly; gradients against central differences of eval (step 1/128 px)
    at 2000 points. Within a step of a kink (a spline cell boundary, a transfer curve's knot, a
    blending triangle's edge; 14-20% of the points in the Rust test, which finds and skips them)
    the differences are off, so the bar is on the 80th percentile of the error."""
    rng = np.random.default_rng(5)
    pts = rng.uniform(-40, 40, size=(2000, 2)).astype(np.float32)
    values, grads = gravel.eval_with_gradient(pts)
    assert values.shape == (2000, 3) and grads.shape == (2000, 3, 2) and grads.dtype == np.float32
    assert np.array_equal(values, gravel.eval(pts))
    h = np.float32(1 / 128)
    fd = np.empty_like(grads, dtype=np.float64)
    for axis in range(2):
        step = np.zeros(2, dtype=np.float32)
        step[axis] = h
        diff = gravel.eval(pts + step).astype(np.float64) - gravel.eval(pts - step)
        fd[:, :, axis] = diff / (2 * float(h))
    rms = np.sqrt(np.mean(grads.astype(np.float64) ** 2))
    err = np.abs(grads - fd).max(axis=(1, 2)) / rms
    # Measured: median 3.7e-5, 80th percentile 6.8e-5, 95th 5.1e-4 of the RMS gradient; the worst
    # (at a kink) 0.04.
    assert np.percentile(err, 80) < 1e-3, np.percentile(err, [50, 80, 95])
    one_value, one_grad = gravel.eval_with_gradient((3.0, 4.0))
    assert one_value.shape == (3,) and one_grad.shape == (3, 2)
    with pytest.raises(pistex.InputError):
        gravel.eval_with_gradient(np.zeros((4, 3)))


def test_a_sub_frame_is_the_same_region_of_the_whole_frame(gravel):
    whole = gravel.render(96, 64, origin=(10.0, -20.0))
    part = gravel.render(32, 16, origin=(10.0 + 40, -20.0 + 8))
    assert np.array_equal(part, whole[8:24, 40:72])


def test_a_tileable_render_repeats_without_a_seam(gravel):
    tile = gravel.render(128, 64, tileable=True)  # period gcd(128, 64) = 64
    assert np.allclose(tile[:, :64], tile[:, 64:], atol=1e-6)
    wrapped = gravel.tileable(64)
    assert wrapped.tileable_period == 64
    bigger = wrapped.render(192, 192)
    assert np.allclose(bigger[:64, :64], bigger[128:, 128:], atol=1e-6)
    assert np.array_equal(wrapped.render(128, 64), tile)


def test_zoomed_out_frames_are_anti_aliased(gravel):
    """At scale 1/8 the finest bands are faded out (frequency clamping): the difference between
    neighbouring pixels falls well below the point-sampled render's. Measured ratio 0.62; bar 0.8."""
    aa = gravel.render(256, 256, scale=0.125)
    point = gravel.render(256, 256, scale=0.125, aa=False)
    rough = lambda im: np.abs(np.diff(im, axis=1)).mean()
    assert rough(aa) < 0.8 * rough(point)


# --- the model file ------------------------------------------------------------------------------


def test_the_model_file_round_trips(gravel, tmp_path):
    text = gravel.to_json()
    assert json.loads(text)["format"] >= 1
    path = tmp_path / "gravel.pistex.json"
    gravel.save(path)
    for loaded in (pistex.load(text), pistex.load(path), pistex.load(str(path))):
        assert np.array_equal(loaded.render(64, 48, origin=(3.0, 5.0)), gravel.render(64, 48, origin=(3.0, 5.0)))
        assert np.array_equal(loaded.eval([[1.0, 2.0, 3.0]]), gravel.eval([[1.0, 2.0, 3.0]]))


def test_textures_pickle_as_their_model(gravel):
    for t in (gravel, gravel.tileable(128)):
        back = pickle.loads(pickle.dumps(t))
        assert back.tileable_period == t.tileable_period
        assert np.array_equal(back.render(64, 64), t.render(64, 64))


# --- editing, morphing, comparing ----------------------------------------------------------------


def test_contrast_scales_the_spread(gravel):
    """contrast=0.5 halves each channel's deviation from its median, a linear map of the values:
    measured std ratio 0.49999994–0.5 over four seeds on a 256² render."""
    before = gravel.render(256, 256)
    after = pistex.edit(gravel, contrast=0.5).render(256, 256)
    ratio = after.std(axis=(0, 1)) / before.std(axis=(0, 1))
    assert np.all(np.abs(ratio - 0.5) < 1e-3), ratio


def test_a_band_gain_changes_that_band(gravel):
    """Zeroing the finest two bands removes their energy and leaves the others: against the
    unedited render's report (same noise), band 0 measured −23.7 to −23.9 dB over four seeds
    (bar −15 dB), band 5 +0.06 to +0.09 dB (bar ±0.3 dB)."""
    before = pistex.compare(GRAVEL, gravel.render(1024, 1024))["band_error_db"]
    edited = pistex.edit(gravel, band_gains={0: 0.0, 1: 0.0})
    after = pistex.compare(GRAVEL, edited.render(1024, 1024))["band_error_db"]
    assert after[0] - before[0] < -15.0, (before, after)
    assert abs(after[5] - before[5]) < 0.3, (before, after)
    assert pistex.edit(gravel, band_gains=[(0, 0.0), (1, 0.0)]).to_json() == edited.to_json()


def test_morph_ends_are_its_inputs():
    rock = pistex.analyze(ROCK, seed=TEST_SEED)
    sand = pistex.analyze(SAND, seed=TEST_SEED)
    assert np.array_equal(pistex.morph(rock, sand, 0.0).render(64, 64), rock.render(64, 64))
    assert np.array_equal(pistex.morph(rock, sand, 1.0).render(64, 64), sand.render(64, 64))
    mid = pistex.morph(rock, sand, 0.5).render(256, 256).mean()
    a, b = rock.render(256, 256).mean(), sand.render(256, 256).mean()
    assert min(a, b) < mid < max(a, b)


def test_compare_matches_a_photo_with_itself():
    r = pistex.compare(ROCK, read_png(ROCK))
    assert r["mean_band_error_db"] == 0 and r["mean_wasserstein"] == 0 and r["covariance_error"] == 0


# --- shaders -------------------------------------------------------------------------------------


def test_shaders_are_text_or_spirv(gravel):
    wgsl = gravel.shader("wgsl", "function")
    assert isinstance(wgsl, str) and "fn eval(" in wgsl
    assert "void main" in gravel.shader("glsl-es", "fragment")
    spv = gravel.shader("spv", "compute", bind=True)
    assert isinstance(spv, bytes) and spv[:4] == (0x07230203).to_bytes(4, "little")
    tile_2d, tile_3d = gravel.shader_tiles()
    rows = 128 * gravel.bands if gravel.is_anisotropic else 128  # one tile per band if directional
    assert tile_2d.shape == (rows, 128) and tile_3d.shape == (64, 64, 64)
    assert abs(float(tile_2d.mean())) < 0.05 and 0.1 < float(tile_2d.std()) < 10


# --- errors --------------------------------------------------------------------------------------


def test_a_missing_file_is_a_file_error_naming_it(tmp_path):
    missing = tmp_path / "nope.png"
    with pytest.raises(pistex.FileError) as e:
        pistex.analyze(missing)
    assert isinstance(e.value, OSError) and isinstance(e.value, pistex.Error)
    assert e.value.errno == errno.ENOENT and e.value.filename == str(missing)
    assert str(missing) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(pistex.FileError):
        pistex.load(tmp_path / "nope.pistex.json")


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: pistex.analyze(np.zeros((8, 8), np.uint8)), "example is 8x8 px; analysis needs at least 16x16"),
        (lambda: pistex.analyze(np.zeros((32, 32), np.int32)), "dtype int32 is not supported"),
        (lambda: pistex.analyze(np.zeros((32, 32, 5), np.uint8)), "is not (H, W) or (H, W, C)"),
        (lambda: pistex.analyze(np.full((32, 32), np.nan, np.float32)), "is not a finite number"),
        (lambda: pistex.analyze(SAND, bands=0), "parameter `bands` = 0 is outside"),
        (lambda: pistex.analyze(SAND, octaves=3), "unknown field `octaves`"),
        (lambda: pistex.analyze(SAND, tiling="square"), "unknown variant `square`"),
        (lambda: pistex.analyze(42), "must be a path or a numpy array, not int"),
        (lambda: pistex.load("{\"format\": 99}"), "model format 99 is not supported"),
    ],
)
def test_bad_input_is_an_input_error_with_the_library_message(call, message):
    with pytest.raises(pistex.InputError) as e:
        call()
    assert isinstance(e.value, ValueError) and isinstance(e.value, pistex.Error)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_a_corrupt_image_is_an_input_error_naming_the_file(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(GRAVEL.read_bytes()[:200])
    with pytest.raises(pistex.InputError, match="failed to read photo .*bad.png: cannot decode image"):
        pistex.analyze(bad)


def test_bad_frames_and_points_are_input_errors(gravel):
    for kwargs in (dict(scale=0.0), dict(origin=(float("inf"), 0.0)), dict(z=float("nan"))):
        with pytest.raises(pistex.InputError, match="invalid render options: parameter"):
            gravel.render(8, 8, **kwargs)
    with pytest.raises(pistex.InputError, match="multiples of 64, not 100x64"):
        gravel.render(100, 64, tileable=True)
    with pytest.raises(pistex.InputError, match="width -8 is out of range"):
        gravel.render(-8, 8)
    with pytest.raises(pistex.InputError, match="period -64 is out of range"):
        gravel.tileable(-64)
    with pytest.raises(pistex.InputError, match="point 1 has a coordinate that is not a finite"):
        gravel.eval([[0.0, 0.0], [np.nan, 1.0]])
    with pytest.raises(pistex.InputError, match="are not \\(N, 2\\)"):
        gravel.eval(np.zeros((4, 5)))
    with pytest.raises(pistex.InputError, match="shading language"):
        gravel.shader("cg")
    with pytest.raises(pistex.InputError, match="band"):
        pistex.edit(gravel, band_gains={40: 1.0})
    with pytest.raises(pistex.InputError, match="parameter `t`"):
        pistex.morph(gravel, gravel, 1.5)
    with pytest.raises(pistex.InputError, match="same channel count"):
        pistex.morph(gravel, pistex.analyze(SAND, bands=4), 0.5)


# --- documentation -------------------------------------------------------------------------------


def test_every_public_callable_has_a_docstring_and_a_signature():
    names = ["analyze", "analyze_maps", "load", "edit", "morph", "compare", "default_params"]
    methods = ["render", "eval", "eval_with_gradient", "tileable", "to_json", "save", "shader", "shader_tiles", "to_dask"]
    material_methods = ["render", "eval", "tileable", "to_json", "save", "to_dask"]
    for f in ([getattr(pistex, n) for n in names] + [getattr(pistex.Texture, m) for m in methods]
              + [getattr(pistex.Material, m) for m in material_methods]):
        assert f.__doc__ and len(f.__doc__) > 40, f
        inspect.signature(f)  # raises without a text signature
    assert "origin=(0.0, 0.0)" in str(inspect.signature(pistex.Texture.render))
    assert "maps=None" in str(inspect.signature(pistex.Material.render))


def test_the_notebook_example_runs(tmp_path):
    """examples/python/texture_from_photo.py end to end, at 256² instead of 4096²."""
    pytest.importorskip("matplotlib")
    import subprocess
    import sys

    from conftest import ROOT

    out = tmp_path / "tile.png"
    script = ROOT / "examples" / "python" / "texture_from_photo.py"
    done = subprocess.run([sys.executable, script, "--size", "256", "--out", out],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    from conftest import read_png

    tile = read_png(out)[..., :3].astype(np.int16)
    assert tile.shape == (256, 256, 3)
    # Tileable: the seam between the right and left edges is no rougher than the image inside
    # (measured 1.0×; a non-tileable render's seam is ~1.4×).
    inside = np.abs(np.diff(tile, axis=1)).mean()
    seam = np.abs(tile[:, -1] - tile[:, 0]).mean()
    assert seam < 1.25 * inside, (seam, inside)
    assert out.with_suffix(".comparison.png").is_file() and out.with_suffix(".pistex.json").is_file()
