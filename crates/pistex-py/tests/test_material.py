"""Materials from Python: pistex.analyze_maps and pistex.load give a Material whose renders are the
command-line tool's `render --maps` files, whose maps keep the photos' statistics, whose normals
are the height's slopes, and whose dask arrays are the one-shot render."""

import pickle
import subprocess

import numpy as np
import pytest

import pistex
from conftest import GRAVEL, TESTDATA, TEST_SEED, read_png

PLASTER = TESTDATA / "maps" / "plaster_cube2"
MAPS = {name: PLASTER / f"{name}.png" for name in ("albedo", "height", "specular")}


@pytest.fixture(scope="module")
def plaster():
    return pistex.analyze_maps(MAPS, seed=TEST_SEED)


def run(cli, *args):
    done = subprocess.run([cli, "--quiet", *map(str, args)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done


def map_flags():
    return [a for name, path in MAPS.items() for a in ("--map", f"{name}={path}")]


def test_analyze_maps_writes_the_model_file_the_cli_writes(cli, tmp_path, plaster):
    out = tmp_path / "plaster.pistex.json"
    run(cli, "analyze", *map_flags(), "-o", out, "--seed", TEST_SEED)
    assert plaster.to_json() == out.read_text()


def test_load_gives_a_material_for_a_model_with_maps(tmp_path, plaster):
    path = tmp_path / "plaster.pistex.json"
    plaster.save(path)
    loaded = pistex.load(path)
    assert isinstance(loaded, pistex.Material)
    assert loaded.maps == ["albedo", "height", "specular"]
    assert loaded.map_channels == {"albedo": 3, "height": 1, "specular": 1}
    assert loaded.example_size == (512, 512) and loaded.seed == TEST_SEED
    assert loaded.render(40, 24, "height").tobytes() == plaster.render(40, 24, "height").tobytes()
    # A photo's model stays a Texture, unless a Material is asked for: its one map, "albedo", is
    # the texture's render.
    gravel = pistex.analyze(GRAVEL, seed=TEST_SEED)
    assert isinstance(pistex.load(gravel.to_json()), pistex.Texture)
    as_material = pistex.load(gravel.to_json(), material=True)
    assert as_material.maps == ["albedo"]
    assert as_material.render(48, 32, "albedo").tobytes() == gravel.render(48, 32).tobytes()


FRAMES = [
    (["--size", "96x64"], dict(width=96, height=64)),
    (["--size", "80x48", "--origin", "-313.7,41.2", "--scale", "2.5"],
     dict(width=80, height=48, origin=(-313.7, 41.2), scale=2.5)),
    (["--size", "64", "--scale", "0.2"], dict(width=64, height=64, scale=0.2)),
    (["--size", "128x64", "--tileable"], dict(width=128, height=64, tileable=True)),
]


@pytest.mark.parametrize("flags, frame", FRAMES, ids=[" ".join(f) for f, _ in FRAMES])
def test_render_gives_the_maps_the_cli_writes(cli, tmp_path, plaster, flags, frame):
    """Every map and the normal map of `pistex render --maps all` (8-bit PNGs, decoded by Pillow)
    are the Python render's values stored as 8 bits: round(255 v), normals round(255 (n + 1) / 2)."""
    model = tmp_path / "plaster.pistex.json"
    plaster.save(model)
    out = tmp_path / "maps"
    out.mkdir()
    run(cli, "render", model, "--maps", "all", "-o", out, *flags)
    got = plaster.render(**frame)
    assert list(got) == ["albedo", "height", "specular", "normal"]
    for name, values in got.items():
        stored = read_png(out / f"{name}.png")
        if stored.ndim == 2:
            stored = stored[:, :, None]
        if name == "normal":
            values = (values + 1) / 2
        expected = np.round(np.clip(values, 0, 1) * 255)
        assert stored.shape == values.shape, name
        # A value within f32 rounding of a half step may round either way: at most a few pixels.
        diff = np.abs(stored.astype(np.int32) - expected.astype(np.int32))
        assert diff.max() <= 1 and (diff > 0).mean() < 1e-3, (name, diff.max(), (diff > 0).mean())


def test_rendered_maps_have_the_photos_statistics(plaster):
    """Each map's render, over a frame 4x the maps' area, has the mean and spread of its photo.
    Measured over seeds 0x5EED, 1, 2: |mean difference| <= 0.005, spread ratio 0.945..1.032."""
    got = plaster.render(1024, 1024)
    for name, path in MAPS.items():
        photo = read_png(path).astype(np.float64) / 255
        photo = photo[..., :3] if photo.ndim == 3 else photo[..., None]
        render = got[name]
        assert render.shape[2] == photo.shape[2]
        for c in range(photo.shape[2]):
            mean_p, mean_r = photo[..., c].mean(), render[..., c].mean()
            sd_p, sd_r = photo[..., c].std(), render[..., c].std()
            assert abs(mean_r - mean_p) < 0.015, (name, c, mean_p, mean_r)
            assert abs(sd_r / sd_p - 1) < 0.10, (name, c, sd_p, sd_r)


def test_maps_picks_one_map_or_a_list(plaster):
    every = plaster.render(40, 24, origin=(3.0, -7.0))
    assert plaster.render(40, 24, "specular", origin=(3.0, -7.0)).tobytes() == every["specular"].tobytes()
    some = plaster.render(40, 24, ["normal", "albedo"], origin=(3.0, -7.0))
    assert list(some) == ["normal", "albedo"]
    assert some["albedo"].tobytes() == every["albedo"].tobytes()
    # The solid texture has no normal map: None leaves it out, naming it is an error.
    solid = plaster.render(40, 24, z=5.5)
    assert list(solid) == ["albedo", "height", "specular"]
    with pytest.raises(pistex.InputError, match="normal map is 2D"):
        plaster.render(8, 8, "normal", z=1.0)


def test_render_is_eval_at_pixel_centres(plaster):
    """The raster path against point evaluation at origin + (i + 0.5) / scale, every map, to the
    raster path's rounding; normals from the same gradient as the render's."""
    for origin, scale, z in [((17.0, -33.5), 1.0, None), ((-313.7, 41.2), 2.5, None),
                              ((5.0, 9.0), 1.0, 12.25)]:
        image = plaster.render(40, 24, origin=origin, scale=scale, z=z, aa=False)
        xs = origin[0] + (np.arange(40) + 0.5) / scale
        ys = origin[1] + (np.arange(24) + 0.5) / scale
        gx, gy = np.meshgrid(xs, ys)
        pts = [gx.ravel(), gy.ravel()] + ([] if z is None else [np.full(gx.size, z)])
        values = plaster.eval(np.stack(pts, axis=1))
        assert list(values) == list(image)
        for name, v in values.items():
            v = v.reshape(image[name].shape)
            assert np.allclose(v, image[name], rtol=0, atol=1e-5), (name, np.abs(v - image[name]).max())
    single = plaster.eval((3.5, 4.5), "albedo")
    assert single.shape == (3,)
    assert plaster.eval(np.empty((0, 2)), "height").shape == (0, 1)


def test_normals_are_the_heights_slopes(plaster):
    """Unit normals normalize(-s dh/dx, s dh/dy, 1) (OpenGL: green up, y down the image), the
    slopes measured here by central differences of the height, and the DirectX normal the OpenGL
    one with green flipped."""
    rng = np.random.default_rng(5)
    p = rng.uniform(-500, 500, size=(200, 2))
    n = plaster.eval(p, "normal")
    assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-5)
    h = 1e-2
    dx = (plaster.eval(p + [h, 0], "height") - plaster.eval(p - [h, 0], "height"))[:, 0] / (2 * h)
    dy = (plaster.eval(p + [0, h], "height") - plaster.eval(p - [0, h], "height"))[:, 0] / (2 * h)
    s, convention = plaster.normal_defaults
    assert convention == "opengl"
    v = np.stack([-s * dx, s * dy, np.ones_like(dx)], axis=1)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    # Central differences straddle the height's kinks (clamps, blending edges) at a few points.
    close = np.abs(v - n).max(axis=1) < 2e-2
    assert close.mean() > 0.95, close.mean()
    flat = plaster.eval(p, "normal", normal_strength=0)
    assert np.allclose(flat, [0, 0, 1])
    dxn = plaster.eval(p, "normal", normal_convention="directx")
    assert np.allclose(dxn, n * [1, -1, 1], atol=1e-6)


def test_a_tileable_material_repeats_and_pickles_with_its_period(plaster):
    tiled = plaster.tileable(64)
    image = tiled.render(128, 128, "albedo")
    # The same noise one period on, to f32 rounding of the coordinates.
    assert np.allclose(image[:64], image[64:], atol=1e-5)
    assert np.allclose(image[:, :64], image[:, 64:], atol=1e-5)
    again = pickle.loads(pickle.dumps(tiled))
    assert again.tileable_period == 64
    assert again.render(128, 128, "albedo").tobytes() == image.tobytes()
    assert pickle.loads(pickle.dumps(plaster)).to_json() == plaster.to_json()


def test_dask_chunks_are_the_one_shot_render(plaster):
    """Ragged chunks computed by dask equal the one-shot render bit for bit, for every map and the
    normals; maps computed together share their chunks' renders."""
    dask = pytest.importorskip("dask")
    for frame in [dict(origin=(-40.5, 17.25), scale=0.7), dict(origin=(5.0, 6.0), z=9.5)]:
        lazy = plaster.to_dask((150, 200), chunks=(64, 96), **frame)
        direct = plaster.render(200, 150, **frame)
        assert list(lazy) == list(direct)
        (computed,) = dask.compute(lazy, scheduler="threads")
        for name, array in computed.items():
            assert lazy[name].numblocks == (3, 3, 1)
            assert array.dtype == np.float32 and array.tobytes() == direct[name].tobytes(), name
        keys = set().union(*(a.__dask_graph__().keys() for a in lazy.values()))
        renders = [k for k in keys if isinstance(k, tuple) and k[0].startswith("pistex-material-")]
        assert len(renders) == 9
    one = plaster.tileable(64).to_dask((128, 128), "height", chunks=50).compute(scheduler="threads")
    assert one.tobytes() == plaster.tileable(64).render(128, 128, "height").tobytes()


def test_material_errors_speak_python(plaster, tmp_path):
    with pytest.raises(pistex.InputError, match='no map "rough"; its maps are "albedo", "height", "specular", and "normal"'):
        plaster.render(8, 8, "rough")
    with pytest.raises(pistex.InputError, match="maps must be a map name"):
        plaster.render(8, 8, 3)
    with pytest.raises(pistex.InputError, match="normal_convention"):
        plaster.render(8, 8, "normal", normal_convention="up")
    small = read_png(MAPS["height"])[:100, :100]
    with pytest.raises(pistex.InputError, match='map "height" array is 100x100 px but map "albedo" .*albedo.png is 512x512'):
        pistex.analyze_maps({"albedo": MAPS["albedo"], "height": small})
    with pytest.raises(pistex.InputError, match="maps is empty"):
        pistex.analyze_maps({})
    with pytest.raises(pistex.InputError, match="maps must be"):
        pistex.analyze_maps("albedo.png")
    with pytest.raises(pistex.FileError, match="missing.png"):
        pistex.analyze_maps({"albedo": tmp_path / "missing.png"})
    gravel = pistex.analyze(GRAVEL, seed=TEST_SEED)
    with pytest.raises(pistex.InputError, match="cannot morph a Texture with a Material"):
        pistex.morph(gravel, plaster, 0.5)
    with pytest.raises(pistex.InputError, match="must be a pistex.Texture or pistex.Material, not str"):
        pistex.edit("model.json", contrast=2)
    # Whatever edit answers for a material, it names no Rust type.
    try:
        edited = pistex.edit(plaster, band_gains={0: 0.5})
    except pistex.InputError as e:
        assert "::" not in str(e) and "cannot edit the material" in str(e), str(e)
    else:
        assert isinstance(edited, pistex.Material)
