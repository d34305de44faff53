"""Texture.to_dask on a distributed.LocalCluster of 2 worker processes: chunks are the direct
render's pixels, and a 32768² Zarr render completes with bounded memory per worker."""

import resource
import time

import numpy as np
import pytest

import pistex
from conftest import GRAVEL, TEST_SEED

da = pytest.importorskip("dask.array")
distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def client():
    # One render thread per worker: the two processes share the cores instead of each spreading
    # its render over all of them (1.7x faster on 2 cores, docs/PYTHON.md).
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
        env={"RAYON_NUM_THREADS": "1"},
    )
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


def peak_rss_mb(client):
    """Peak resident memory of each worker process in MB (ru_maxrss is in kB on Linux)."""
    peaks = client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    return {w: kb / 1024 for w, kb in peaks.items()}


@pytest.mark.parametrize(
    "frame",
    [
        dict(origin=(0.0, 0.0), scale=1.0),
        dict(origin=(-40.5, 17.25), scale=0.7),
        dict(origin=(1e4, -3e3), scale=0.2, aa=False),
        dict(origin=(5.0, 6.0), scale=1.5, z=9.5),
    ],
)
def test_chunks_are_the_direct_render(client, gravel, frame):
    """Ragged chunks (300 = 128 + 128 + 44 rows, 500 = 5·96 + 20 columns) computed by the workers
    equal the same regions of one direct render, bit for bit."""
    lazy = gravel.to_dask((300, 500), chunks=(128, 96), **frame)
    assert lazy.shape == (300, 500, 3) and lazy.dtype == np.float32
    assert lazy.numblocks == (3, 6, 1)
    got = lazy.compute()
    assert got.tobytes() == gravel.render(500, 300, **frame).tobytes()


def test_a_tileable_texture_travels_with_its_period(client, gravel):
    tiled = gravel.tileable(128)
    got = tiled.to_dask((256, 256), chunks=100).compute()
    assert got.tobytes() == tiled.render(256, 256).tobytes()


def test_a_32768_zarr_render_completes_in_bounded_memory(client, tmp_path):
    """1.07 Gpx (12.9 GB as float32) rendered by two workers into Zarr as 8-bit RGB, 64 chunks of
    4096²: each worker holds a few chunks at a time, never the image. The fast model (periodic
    tiling) keeps the test's time bounded: measured 141 s on the 2-core development machine with
    another build running (load average 4), peak RSS 664 MB per worker, the same as for a 16384²
    render (668 MB); the bar (2.5 GB) is far below the 12.9 GB of the float image or the 3.2 GB
    of the 8-bit one."""
    zarr = pytest.importorskip("zarr")
    texture = pistex.analyze(GRAVEL, seed=TEST_SEED, tiling="periodic")
    side, chunk = 32768, 4096
    lazy = texture.to_dask((side, side), chunks=chunk, origin=(-1000.0, 250.0))
    quantised = (lazy.clip(0, 1) * 255 + 0.5).astype(np.uint8)
    path = tmp_path / "big.zarr"
    start = time.perf_counter()
    quantised.to_zarr(str(path))
    seconds = time.perf_counter() - start
    print(f"\n32768² zarr: {seconds:.1f} s, {side * side / seconds / 1e6:.1f} Mpx/s, "
          f"peak RSS per worker {peak_rss_mb(client)} MB")
    stored = zarr.open_array(str(path), mode="r")
    assert stored.shape == (side, side, 3)
    # The last chunk, against a direct render of its region.
    y0 = x0 = side - chunk
    expected = texture.render(chunk, chunk, origin=(-1000.0 + x0, 250.0 + y0))
    expected = (np.clip(expected, 0, 1) * 255 + 0.5).astype(np.uint8)
    assert np.array_equal(stored[y0:, x0:], expected)
    for worker, mb in peak_rss_mb(client).items():
        assert mb < 2500, f"{worker} peaked at {mb:.0f} MB"
