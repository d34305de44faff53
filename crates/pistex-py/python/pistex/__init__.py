"""pistex: procedural isotropic stochastic textures by example.

Turns a photo of a stochastic texture (sand, gravel, rock, wood grain...) into a procedural
texture (Lagae et al. 2010, with pistex's corrections): a few dozen numbers and a seed that
evaluate at any point, at any resolution, with no seams and no size limit.

>>> import pistex
>>> texture = pistex.analyze("testdata/gravel_skimage.png", seed=7)    # or an (H, W, C) array
>>> image = texture.render(1024, 1024)          # (1024, 1024, 3) float32, the photo's units
>>> rgb = texture.eval([[12.5, -3.25]])         # (1, 3), any finite coordinates
>>> json = texture.to_json()                    # the model file, docs/FORMAT.md
>>> big = texture.to_dask((100_000, 100_000), chunks=4096)   # lazy, rendered by dask workers
>>> material = pistex.analyze_maps({"albedo": "albedo.png", "height": "height.png"})
>>> maps = material.render(512, 512)            # {"albedo": (512, 512, 3), "height": (512, 512, 1),
...                                             #  "normal": (512, 512, 3)}

Coordinates are exemplar pixels (x right, y down); values are the photo's stored values scaled to
0..1 for 8- and 16-bit photos (value / 255, / 65535), float photos' values as given. Errors are
:class:`pistex.Error`: :class:`InputError` (a ``ValueError``) or :class:`FileError` (an ``OSError``).
"""

from ._errors import Error, FileError, InputError
from ._pistex import (
    Material,
    Texture,
    __version__,
    analyze,
    analyze_maps,
    compare,
    default_params,
    edit,
    load,
    morph,
)

__all__ = [
    "Error",
    "FileError",
    "InputError",
    "Material",
    "Texture",
    "__version__",
    "analyze",
    "analyze_maps",
    "compare",
    "default_params",
    "edit",
    "load",
    "morph",
]
