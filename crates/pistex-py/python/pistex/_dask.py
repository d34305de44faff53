"""Texture.to_dask and Material.to_dask: lazy dask arrays rendered chunk by chunk on dask workers.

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


def _frame(shape, chunks, default_chunks, origin, scale, z):
    """The checked (height, width), the chunks' (rows, cols) and the frame's origin, scale and z
    as floats."""
    import dask.array as da

    height, width = (int(v) for v in shape)
    if height < 1 or width < 1:
        from ._errors import InputError

        raise InputError(f"shape {tuple(shape)} is empty; give (height, width) >= 1")
    origin = (float(origin[0]), float(origin[1]))
    scale = float(scale)
    z = None if z is None else float(z)
    if chunks is None:
        chunks = default_chunks
    if isinstance(chunks, tuple) and len(chunks) == 3:
        chunks = chunks[:2]
    rows, cols = da.core.normalize_chunks(chunks, shape=(height, width), dtype=np.float32)
    return (height, width), (rows, cols), origin, scale, z


def _array(name, rows, cols, channels, task):
    """The (height, width, channels) float32 dask array whose chunk at pixel (x0, y0) of size
    w x h is the task ``task(x0, y0, w, h)``."""
    import dask.array as da
    from dask.highlevelgraph import HighLevelGraph

    y_starts = np.cumsum((0,) + rows[:-1])
    x_starts = np.cumsum((0,) + cols[:-1])
    graph = {}
    for (i, (y0, h)), (j, (x0, w)) in itertools.product(
        enumerate(zip(y_starts, rows)), enumerate(zip(x_starts, cols))
    ):
        graph[(name, i, j, 0)] = task(int(x0), int(y0), w, h)
    hlg = HighLevelGraph.from_collections(name, graph, dependencies=())
    return da.Array(hlg, name, chunks=(rows, cols, (channels,)), dtype=np.float32,
                    meta=np.empty((0, 0, 0), dtype=np.float32))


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
    from dask.base import tokenize

    (height, width), (rows, cols), origin, scale, z = _frame(shape, chunks, 4096, origin, scale, z)
    model_json = texture.to_json()
    period = texture.tileable_period
    name = "pistex-render-" + tokenize(model_json, period, height, width, rows, cols, origin, scale, z, aa)
    return _array(name, rows, cols, 3, lambda x0, y0, w, h: (
        _render_chunk, model_json, period, x0, y0, w, h, origin, scale, z, aa,
    ))


@functools.lru_cache(maxsize=8)
def _material(model_json: str, period):
    from . import load

    material = load(model_json, material=True)
    return material.tileable(period) if period is not None else material


def _render_material_chunk(model_json, period, x0, y0, width, height, origin, scale, z, aa, normal):
    """Every output (and the normals) of pixels [x0, x0 + width) x [y0, y0 + height) of the
    frame, (height, width, K) (runs on a worker)."""
    material = _material(model_json, period)
    chunk_origin = (origin[0] + x0 / scale, origin[1] + y0 / scale)
    return material._render_outputs(width, height, chunk_origin, scale, z, aa, normal)


def material_to_dask(material, shape, parts, single, outputs, chunks=None, origin=(0.0, 0.0),
                     scale=1.0, z=None, aa=True, normal=None):
    """Lazy dask arrays of a material's maps; see Material.to_dask. One graph renders every
    output of each chunk (and the normals, when a part asks for them); each map is a slice of
    its channels, so maps computed together share the chunks' renders."""
    from dask.base import tokenize

    (height, width), (rows, cols), origin, scale, z = _frame(shape, chunks, 2048, origin, scale, z)
    model_json = material.to_json()
    period = material.tileable_period
    k = outputs + (3 if normal is not None else 0)
    name = "pistex-material-" + tokenize(
        model_json, period, height, width, rows, cols, origin, scale, z, aa, normal
    )
    whole = _array(name, rows, cols, k, lambda x0, y0, w, h: (
        _render_material_chunk, model_json, period, x0, y0, w, h,
        origin, scale, z, aa, normal,
    ))
    arrays = {map_name: whole[:, :, start:start + count] for map_name, start, count in parts}
    if single:
        return next(iter(arrays.values()))
    return arrays
