"""Throughput and memory of Texture.to_dask on a LocalCluster: 1 worker against 2.

A benchmark, not a test (machines are shared and noisy): run it on a quiet machine and quote the
machine with the figures (docs/PYTHON.md). Renders a SIDE² 8-bit Zarr with CHUNK² chunks from the
gravel photo's model with periodic tiling, for each worker count, and prints wall time, Mpx/s and
each worker's peak RSS.

    python crates/pistex-py/bench/dask_render.py [--side 16384] [--chunk 4096] [--rayon-threads N]

--rayon-threads sets RAYON_NUM_THREADS in the workers (default: unset, each render uses every core).
"""

import argparse
import pathlib
import resource
import shutil
import tempfile
import time

import numpy as np

import pistex

ROOT = pathlib.Path(__file__).resolve().parents[3]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--side", type=int, default=16384)
    p.add_argument("--chunk", type=int, default=4096)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--rayon-threads", type=int, default=None)
    p.add_argument("--tiling", default="periodic")
    args = p.parse_args()

    import distributed

    texture = pistex.analyze(ROOT / "testdata" / "gravel_skimage.png", seed=7, tiling=args.tiling)
    env = {} if args.rayon_threads is None else {"RAYON_NUM_THREADS": str(args.rayon_threads)}
    for n in args.workers:
        with distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                      dashboard_address=None, env=env) as cluster, \
                distributed.Client(cluster) as client:
            lazy = texture.to_dask((args.side, args.side), chunks=args.chunk)
            quantised = (lazy.clip(0, 1) * 255 + 0.5).astype(np.uint8)
            out = pathlib.Path(tempfile.mkdtemp()) / "bench.zarr"
            start = time.perf_counter()
            quantised.to_zarr(str(out))
            seconds = time.perf_counter() - start
            peaks = client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
            shutil.rmtree(out.parent)
            mpx = args.side**2 / seconds / 1e6
            rss = ", ".join(f"{kb / 1024:.0f}" for kb in peaks.values())
            print(f"{n} worker(s) x 1 thread, RAYON_NUM_THREADS={env.get('RAYON_NUM_THREADS', 'unset')}, "
                  f"tiling={args.tiling}: {args.side}² in {seconds:.1f} s = {mpx:.1f} Mpx/s; "
                  f"peak RSS per worker {rss} MB")


if __name__ == "__main__":
    main()
