"""Python and the command-line tool, two independent paths through the library, give the same
bytes: the same model file for the same photo and parameters, the same pixels (the CLI's `.npy`
output) for the same model and frame."""

import subprocess

import numpy as np
import pytest

import pistex
from conftest import GRAVEL, ROCK, TEST_SEED


def run(cli, *args):
    done = subprocess.run([cli, "--quiet", *map(str, args)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done


@pytest.mark.parametrize(
    "photo, flags, params",
    [
        (GRAVEL, ["--seed", TEST_SEED], dict(seed=TEST_SEED)),
        (ROCK, ["--seed", 3, "--bands", 6, "--tiling", "periodic", "--isotropic"],
         dict(seed=3, bands=6, tiling="periodic", harmonics=0)),
    ],
)
def test_analyze_writes_the_model_file_the_cli_writes(cli, tmp_path, photo, flags, params):
    out = tmp_path / "model.pistex.json"
    run(cli, "analyze", photo, "-o", out, *flags)
    assert pistex.analyze(photo, **params).to_json() == out.read_text()


FRAMES = [
    # (CLI flags, render keyword arguments)
    (["--size", "96x64"], dict(width=96, height=64)),
    (["--size", "80x48", "--origin", "-313.7,41.2", "--scale", "2.5"],
     dict(width=80, height=48, origin=(-313.7, 41.2), scale=2.5)),
    (["--size", "64", "--scale", "0.2"], dict(width=64, height=64, scale=0.2)),
    (["--size", "64", "--scale", "0.2", "--no-aa"], dict(width=64, height=64, scale=0.2, aa=False)),
    (["--size", "48x40", "--z", "7.25", "--origin", "3,4"], dict(width=48, height=40, z=7.25, origin=(3, 4))),
    (["--size", "128x64", "--tileable"], dict(width=128, height=64, tileable=True)),
]


@pytest.mark.parametrize("flags, frame", FRAMES, ids=[" ".join(f) for f, _ in FRAMES])
def test_render_gives_the_pixels_the_cli_gives(cli, tmp_path, flags, frame):
    model = tmp_path / "gravel.pistex.json"
    run(cli, "analyze", GRAVEL, "-o", model, "--seed", TEST_SEED)
    out = tmp_path / "out.npy"
    run(cli, "render", model, "-o", out, *flags)
    expected = np.load(out)
    got = pistex.load(model).render(**frame)
    assert got.shape == expected.shape and got.dtype == expected.dtype
    assert got.tobytes() == expected.tobytes()


def test_shader_gives_the_text_the_cli_gives(cli, tmp_path, gravel):
    model = tmp_path / "gravel.pistex.json"
    gravel.save(model)
    out = tmp_path / "gravel.glsl"
    run(cli, "shader", model, "--lang", "glsl", "--entry", "solid", "-o", out)
    assert pistex.load(model).shader("glsl", "solid") == out.read_text()
    tile_2d, tile_3d = gravel.shader_tiles()
    assert tile_2d.astype("<f4").tobytes() == (tmp_path / "gravel.glsl.tile2d.f32").read_bytes()
    assert tile_3d.astype("<f4").tobytes() == (tmp_path / "gravel.glsl.tile3d.f32").read_bytes()


def test_compare_reports_what_the_cli_reports(cli, tmp_path, gravel):
    import json

    candidate = tmp_path / "candidate.png"
    run(cli, "render", _saved(gravel, tmp_path), "-o", candidate, "--size", "256")
    done = run(cli, "compare", GRAVEL, candidate, "--json")
    assert pistex.compare(GRAVEL, candidate) == json.loads(done.stdout)


def test_edit_and_morph_write_what_the_cli_writes(cli, tmp_path, gravel):
    """Both start from the same model file (whose weights_3d the edit carries along)."""
    model = _saved(gravel, tmp_path)
    source = pistex.load(model)
    out = tmp_path / "edited.pistex.json"
    run(cli, "edit", model, "-o", out, "--band-gain", "0=0.5,2=1.5", "--contrast", "0.8")
    edited = pistex.edit(source, band_gains={0: 0.5, 2: 1.5}, contrast=0.8)
    assert edited.to_json() == out.read_text()
    morphed = tmp_path / "morphed.pistex.json"
    run(cli, "morph", model, out, "-t", "0.25", "-o", morphed)
    assert pistex.morph(source, pistex.load(out), 0.25).to_json() == morphed.read_text()


def _saved(texture, tmp_path):
    path = tmp_path / "saved.pistex.json"
    texture.save(path)
    return path
