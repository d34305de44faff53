"""Texture.to_dask: a lazy dask array rendered chunk by chunk on dask workers.

Each task carries the model as its JSON text (docs/FORMAT.md; a few kilobytes) and a frame; a
worker builds the texture once per model (cached) and renders the chunk with Texture.render, the
frame's origin moved to the chunk's first pixel. Pixel (i, j) of the array shows the texture at
origin + ((i + 0.5) / scale, (j + 0.5) / scale), as in a direct render, so a chunk equals the same
region of ``render`` of the whole frame.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np


@functools.lru_cache(maxsize=8)
def _texture(model_json: str, period):
    from . import load

    texture = load(model_json)
    return texture.tileable(period) if period is not None else texture


def _render_chunk(model_json, period, x0, y0, width, height, origin, scale, z, aa):
    """Renders pixels [x0, x0 + width) x [y0, y0 + height) of the frame (runs on a worker)."""
    texture = _texture(model_json, period)
    chunk_origin = (origin[0] + x0 / scale, origin[1] + y0 / scale)
    return texture.render(width, height, origin=chunk_origin, scale=scale, z=z, aa=aa)


def to_dask(texture, shape, chunks=None, origin=(0.0, 0.0), scale=1.0, z=None, aa=True):
    """A lazy (height, width, 3) float32 dask array of the frame; see Texture.to_dask."""
    import dask.array as da
    from dask.base import tokenize
    from dask.highlevelgraph import HighLevelGraph

    height, width = (int(v) for v in shape)
    if height < 1 or width < 1:
        from ._errors import InputError

        raise InputError(f"shape {tuple(shape)} is empty; give (height, width) >= 1")
    origin = (float(origin[0]), float(origin[1]))
    scale = float(scale)
    z = None if z is None else float(z)
    if chunks is None:
        chunks = 4096
    if isinstance(chunks, tuple) and len(chunks) == 3:
        chunks = chunks[:2]
    rows, cols = da.core.normalize_chunks(chunks, shape=(height, width), dtype=np.float32)
    model_json = texture.to_json()
    period = texture.tileable_period
    name = "pistex-render-" + tokenize(model_json, period, height, width, rows, cols, origin, scale, z, aa)
    y_starts = np.cumsum((0,) + rows[:-1])
    x_starts = np.cumsum((0,) + cols[:-1])
    graph = {}
    for (i, (y0, h)), (j, (x0, w)) in itertools.product(
        enumerate(zip(y_starts, rows)), enumerate(zip(x_starts, cols))
    ):
        graph[(name, i, j, 0)] = (
            _render_chunk, model_json, period, int(x0), int(y0), w, h, origin, scale, z, aa,
        )
    hlg = HighLevelGraph.from_collections(name, graph, dependencies=())
    return da.Array(hlg, name, chunks=(rows, cols, (3,)), dtype=np.float32,
                    meta=np.empty((0, 0, 0), dtype=np.float32))
