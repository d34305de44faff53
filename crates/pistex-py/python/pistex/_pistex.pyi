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
    @property
    def has_structure(self) -> bool: ...
    def without_structure(self) -> "Texture": ...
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

Maps = Union[str, Iterable[str], None]

class Material:
    """A material: the co-registered maps of one surface as one procedural texture."""

    @property
    def maps(self) -> list[str]: ...
    @property
    def map_channels(self) -> Dict[str, int]: ...
    @property
    def example_size(self) -> Tuple[int, int]: ...
    @property
    def bands(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def normal_defaults(self) -> Tuple[float, str]: ...
    @property
    def tileable_period(self) -> Optional[int]: ...
    def render(
        self,
        width: int,
        height: int,
        maps: Maps = None,
        *,
        origin: Tuple[float, float] = (0.0, 0.0),
        scale: float = 1.0,
        z: Optional[float] = None,
        aa: bool = True,
        tileable: bool = False,
        normal_strength: Optional[float] = None,
        normal_convention: Optional[str] = None,
    ) -> Union[npt.NDArray[np.float32], Dict[str, npt.NDArray[np.float32]]]:
        """(height, width, C) float32 per map: one array for a name, else a dict."""
    def eval(
        self,
        points: npt.ArrayLike,
        maps: Maps = None,
        *,
        normal_strength: Optional[float] = None,
        normal_convention: Optional[str] = None,
    ) -> Union[npt.NDArray[np.float32], Dict[str, npt.NDArray[np.float32]]]:
        """(N, 2) or (N, 3) points -> (N, C) per map; one array for a name, else a dict."""
    def tileable(self, period: int) -> "Material": ...
    def to_json(self) -> str: ...
    def save(self, path: PathLike) -> None: ...
    def to_dask(
        self,
        shape: Tuple[int, int],
        maps: Maps = None,
        *,
        chunks: Any = None,
        origin: Tuple[float, float] = (0.0, 0.0),
        scale: float = 1.0,
        z: Optional[float] = None,
        aa: bool = True,
        normal_strength: Optional[float] = None,
        normal_convention: Optional[str] = None,
    ) -> Any:
        """A lazy dask.array.Array per map (one for a name, else a dict)."""

def analyze(photo: Photo, /, *, paper: bool = False, **params: Any) -> Texture: ...
def default_params(*, paper: bool = False) -> Dict[str, Any]: ...
def load(source: PathLike, *, material: bool = False) -> Union[Texture, Material]: ...
def analyze_maps(
    maps: Union[Mapping[str, Photo], Iterable[Tuple[str, Photo]]], /, *, paper: bool = False, **params: Any
) -> Material: ...
def edit(
    texture: Union[Texture, Material],
    *,
    band_gains: Optional[Union[Mapping[int, float], Iterable[Tuple[int, float]]]] = None,
    lowpass: Optional[int] = None,
    highpass: Optional[int] = None,
    contrast: Optional[float] = None,
    anisotropy: Optional[float] = None,
    rotate: Optional[float] = None,
) -> Union[Texture, Material]: ...
def morph(a: Union[Texture, Material], b: Union[Texture, Material], t: float) -> Union[Texture, Material]: ...
def compare(photo: Photo, candidate: Photo) -> Dict[str, Any]: ...
