"""Type stubs of the native module (src/*.rs); the docstrings are the native ones."""

import os
from typing import Any, Dict, Iterable, Literal, Mapping, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

PathLike = Union[str, "os.PathLike[str]"]
Photo = Union[PathLike, npt.NDArray[Any]]
Lang = Literal["wgsl", "glsl", "glsl-es", "hlsl", "msl", "spv"]
Entry = Literal["fragment", "solid", "compute", "function"]

class Texture:
    """A procedural texture: a model with its noise tiles built, ready to evaluate."""

    @property
    def example_size(self) -> Tuple[int, int]: ...
    @property
    def channels(self) -> int: ...
    @property
    def bands(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def is_anisotropic(self) -> bool: ...
    @property
    def tileable_period(self) -> Optional[int]: ...
    def render(
        self,
        width: int,
        height: int,
        origin: Tuple[float, float] = (0.0, 0.0),
        scale: float = 1.0,
        z: Optional[float] = None,
        aa: bool = True,
        tileable: bool = False,
    ) -> npt.NDArray[np.float32]:
        """A (height, width, 3) float32 render of the frame."""
    def eval(self, points: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """(N, 2) or (N, 3) points -> (N, 3) values; (2,) or (3,) -> (3,)."""
    def eval_with_gradient(
        self, points: npt.ArrayLike
    ) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """(N, 2) points -> values (N, 3) and gradients (N, 3, 2) [d/dx, d/dy]; (2,) -> (3,), (3, 2)."""
    def tileable(self, period: int) -> "Texture": ...
    def to_json(self) -> str: ...
    def save(self, path: PathLike) -> None: ...
    def shader(self, lang: Lang = "wgsl", entry: Entry = "fragment", bind: bool = False) -> Union[str, bytes]: ...
    def shader_tiles(self) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
    def to_dask(
        self,
        shape: Tuple[int, int],
        chunks: Any = None,
        origin: Tuple[float, float] = (0.0, 0.0),
        scale: float = 1.0,
        z: Optional[float] = None,
        aa: bool = True,
    ) -> Any:
        """A lazy dask.array.Array of shape (height, width, 3), float32."""

def analyze(photo: Photo, /, *, paper: bool = False, **params: Any) -> Texture: ...
def default_params(*, paper: bool = False) -> Dict[str, Any]: ...
def load(source: PathLike) -> Texture: ...
def edit(
    texture: Texture,
    *,
    band_gains: Optional[Union[Mapping[int, float], Iterable[Tuple[int, float]]]] = None,
    lowpass: Optional[int] = None,
    highpass: Optional[int] = None,
    contrast: Optional[float] = None,
    anisotropy: Optional[float] = None,
    rotate: Optional[float] = None,
) -> Texture: ...
def morph(a: Texture, b: Texture, t: float) -> Texture: ...
def compare(photo: Photo, candidate: Photo) -> Dict[str, Any]: ...
