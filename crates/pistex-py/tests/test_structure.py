"""Models with a structure layer (the photo's own detail over the coarse octaves, docs/METHOD.md
§21): `structure=` reaches the analysis, and renders, eval and Dask chunks of a structured model
file give what the command-line tool gives for the same file."""

import json

import numpy as np
import pytest

import pistex
from conftest import TESTDATA, TEST_SEED
from test_cli import run

PEBBLES = TESTDATA / "pebbles_sweethome3d.png"
# A small layer keeps the model file (and the tests) light: a 256² crop of the photo's detail.
SIZE = 256


@pytest.fixture(scope="module")
def structured_file(cli, tmp_path_factory):
    """The pebbles' model with the layer, as `pistex analyze --structure on` writes it."""
    path = tmp_path_factory.mktemp("structure") / "pebbles.pistex.json"
    run(cli, "analyze", PEBBLES, "-o", path, "--seed", TEST_SEED, "--structure", "on",
        "--structure-size", SIZE)
    return path


def test_structure_reaches_the_analysis(cli, structured_file):
    on = pistex.analyze(PEBBLES, seed=TEST_SEED, structure="on", structure_size=SIZE)
    off = pistex.analyze(PEBBLES, seed=TEST_SEED, structure="off")
    assert on.has_structure and not off.has_structure
    model_on, model_off = json.loads(on.to_json()), json.loads(off.to_json())
    assert model_on["format"] == 4 and "structure" in model_on
    assert model_off["format"] == 2 and "structure" not in model_off
    # The same model file as the CLI's for the same photo and parameters.
    assert on.to_json() == structured_file.read_text()
    # structure_size bounds the layer's detail image.
    small = pistex.analyze(PEBBLES, seed=TEST_SEED, structure="on", structure_size=64)
    assert len(small.to_json()) < len(on.to_json()) / 4
    with pytest.raises(pistex.InputError, match="sometimes"):
        pistex.analyze(PEBBLES, structure="sometimes")


def test_without_structure_is_the_gaussian_model(structured_file):
    t = pistex.load(structured_file)
    g = t.without_structure()
    assert t.has_structure and not g.has_structure
    model = json.loads(g.to_json())
    assert model["format"] == 2 and "structure" not in model
    # The layer changes the picture: its detail replaces the fine bands of the Gaussian model.
    a, b = t.render(128, 128), g.render(128, 128)
    assert np.abs(a - b).mean() > 0.01


FRAMES = [
    # (CLI flags, render keyword arguments): scale 1, zoomed in off the origin, zoomed out
    # (anti-aliased: the layer's mips and fade), the same without anti-aliasing, and a slice of the
    # solid texture.
    (["--size", "96x64"], dict(width=96, height=64)),
    (["--size", "80x48", "--origin", "-313.7,41.2", "--scale", "2.5"],
     dict(width=80, height=48, origin=(-313.7, 41.2), scale=2.5)),
    (["--size", "64", "--scale", "0.2"], dict(width=64, height=64, scale=0.2)),
    (["--size", "64", "--scale", "0.3", "--no-aa"], dict(width=64, height=64, scale=0.3, aa=False)),
    (["--size", "48x40", "--z", "7.25", "--origin", "3,4"], dict(width=48, height=40, z=7.25, origin=(3, 4))),
]


@pytest.mark.parametrize("flags, frame", FRAMES, ids=[" ".join(f) for f, _ in FRAMES])
def test_render_of_a_structured_model_gives_the_cli_pixels(cli, tmp_path, structured_file, flags, frame):
    out = tmp_path / "out.npy"
    run(cli, "render", structured_file, "-o", out, *flags)
    expected = np.load(out)
    got = pistex.load(structured_file).render(**frame)
    assert got.shape == expected.shape and got.dtype == expected.dtype
    assert got.tobytes() == expected.tobytes()


def test_eval_of_a_structured_model_is_the_cli_render_at_pixel_centres(cli, tmp_path, structured_file):
    """Point evaluation at origin + (i + 0.5) / scale against the CLI's render of the same frame
    (without anti-aliasing: eval is the unfiltered texture). The CLI has no point evaluation, and
    its raster path sums in another order than `eval`: the two differ by float rounding (measured
    at most 1.8e-7, one or two units in the last place of values near 1, as for the Gaussian model in
    test_api.py); the bar is 1e-6, a fifteenth of a 16-bit level (1.5e-5)."""
    t = pistex.load(structured_file)
    for origin, scale in [((17.0, -33.5), 1.0), ((-313.7, 41.2), 2.5), ((1000.25, 77.5), 0.5)]:
        out = tmp_path / "eval.npy"
        run(cli, "render", structured_file, "-o", out, "--size", "40x24", "--no-aa",
            "--origin", f"{origin[0]},{origin[1]}", "--scale", scale)
        expected = np.load(out)
        xs = origin[0] + (np.arange(40) + 0.5) / scale
        ys = origin[1] + (np.arange(24) + 0.5) / scale
        gx, gy = np.meshgrid(xs, ys)
        values = t.eval(np.stack([gx.ravel(), gy.ravel()], axis=1)).reshape(24, 40, 3)
        err = np.abs(values - expected).max()
        print(f"eval vs the CLI render, origin {origin}, scale {scale}: max |diff| {err:.3g}")
        assert err <= 1e-6, err
        # Single points give what the batch gives.
        assert np.array_equal(t.eval((xs[3], ys[5])), values[5, 3])


@pytest.mark.parametrize(
    "frame, flags",
    [
        (dict(origin=(0.0, 0.0), scale=1.0), []),
        (dict(origin=(-40.5, 17.25), scale=0.7), ["--origin", "-40.5,17.25", "--scale", "0.7"]),
    ],
)
def test_dask_chunks_of_a_structured_model_are_the_cli_render(cli, tmp_path, structured_file, frame, flags):
    """Ragged chunks (200 = 64 + 64 + 64 + 8 rows, 300 = 3·96 + 12 columns) computed by dask's
    threads equal the CLI's render of the whole frame, bit for bit."""
    pytest.importorskip("dask.array")
    out = tmp_path / "whole.npy"
    run(cli, "render", structured_file, "-o", out, "--size", "300x200", *flags)
    lazy = pistex.load(structured_file).to_dask((200, 300), chunks=(64, 96), **frame)
    assert lazy.numblocks == (4, 4, 1)
    got = lazy.compute(scheduler="threads")
    assert got.tobytes() == np.load(out).tobytes()


def test_zarr_of_a_structured_model_is_the_cli_render(cli, tmp_path, structured_file):
    zarr = pytest.importorskip("zarr")
    pytest.importorskip("dask.array")
    out = tmp_path / "whole.npy"
    run(cli, "render", structured_file, "-o", out, "--size", "160x96", "--origin", "5,-7")
    lazy = pistex.load(structured_file).to_dask((96, 160), chunks=64, origin=(5.0, -7.0))
    store = tmp_path / "pebbles.zarr"
    lazy.to_zarr(str(store), compute=True)
    got = np.asarray(zarr.open(str(store), mode="r")[:])
    assert got.tobytes() == np.load(out).tobytes()
