"""Type stubs of the native module (PyO3). See voronoi_quality for the documented wrappers."""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Domain = Tuple[float, float, float, float]
_Image = npt.NDArray[np.uint8]
_Points = npt.NDArray[np.float64]
_Path = Union[str, PathLike]

class Tessellation:
    """A clipped Voronoi tessellation; its arrays are read-only views of its buffers."""

    @property
    def cell_count(self) -> int: ...
    @property
    def input_count(self) -> int: ...
    @property
    def domain(self) -> _Domain: ...
    @property
    def areas(self) -> npt.NDArray[np.float64]: ...
    @property
    def perimeters(self) -> npt.NDArray[np.float64]: ...
    @property
    def quality(self) -> npt.NDArray[np.float64]: ...
    @property
    def on_border(self) -> npt.NDArray[np.bool_]: ...
    @property
    def sites(self) -> _Points: ...
    @property
    def vertices(self) -> _Points: ...
    @property
    def offsets(self) -> npt.NDArray[np.uint32]: ...
    @property
    def labels(self) -> npt.NDArray[np.int32]: ...
    @property
    def site_cell(self) -> npt.NDArray[np.uint32]: ...
    @property
    def q_all(self) -> float: ...
    def summary(self, bins: int = 10) -> Dict[str, Any]: ...
    def cell(self, c: int) -> Dict[str, Any]: ...
    def __len__(self) -> int: ...

class Density:
    """A pixel density on the domain of an image, for the Lloyd steps."""

    @staticmethod
    def uniform(width: int, height: int) -> Density: ...
    @staticmethod
    def intensity(
        image: _Image, floor: float = 1.0, inverted: bool = False, rgb: bool = False
    ) -> Density: ...
    @staticmethod
    def from_array(values: npt.NDArray[np.float32], floor: float = 0.0) -> Density: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def total_mass(self) -> float: ...
    @property
    def domain(self) -> _Domain: ...

def _reads_in_place(image: _Image, rgb: bool = False) -> bool: ...
def to_gray(image: _Image, rgb: bool = False) -> _Image: ...
def load_image(path: _Path, *, lenient: bool = False, ignore_orientation: bool = False) -> _Image: ...
def tessellate(points: _Points, domain: _Domain, threads: int = 0) -> Tessellation: ...
def good_features_to_track(
    image: _Image,
    max_corners: int = 0,
    quality_level: float = 0.01,
    min_distance: float = 1.0,
    block_size: int = 3,
    gradient_size: int = 3,
    use_harris: bool = False,
    k: float = 0.04,
    rgb: bool = False,
) -> _Points: ...
def corner_harris(
    image: _Image, block_size: int = 3, ksize: int = 3, k: float = 0.04, rgb: bool = False
) -> npt.NDArray[np.float32]: ...
def corner_min_eigen_val(
    image: _Image, block_size: int = 3, ksize: int = 3, rgb: bool = False
) -> npt.NDArray[np.float32]: ...
def harris_maxima(
    image: _Image,
    block_size: int = 3,
    ksize: int = 3,
    k: float = 0.04,
    quality_level: float = 0.01,
    rgb: bool = False,
) -> _Points: ...
def canny(
    image: _Image,
    low: float = 50.0,
    high: float = 150.0,
    aperture_size: int = 3,
    l2_gradient: bool = False,
    rgb: bool = False,
) -> _Image: ...
def canny_sites(
    image: _Image,
    low: float = 50.0,
    high: float = 150.0,
    aperture_size: int = 3,
    l2_gradient: bool = False,
    thinning: str = "none",
    thinning_value: int = 0,
    rgb: bool = False,
) -> _Points: ...
def detect_keypoints(
    image: _Image,
    n_features: int = 0,
    n_octave_layers: int = 3,
    contrast_threshold: float = 0.04,
    edge_threshold: float = 10.0,
    sigma: float = 1.6,
    upsample: bool = True,
    rgb: bool = False,
    orientations: bool = True,
) -> Dict[str, np.ndarray]: ...
def keypoint_sites(
    image: _Image,
    n_features: int = 0,
    n_octave_layers: int = 3,
    contrast_threshold: float = 0.04,
    edge_threshold: float = 10.0,
    sigma: float = 1.6,
    upsample: bool = True,
    rgb: bool = False,
) -> _Points: ...
def modal_sites(
    image: _Image, max_count: int = 0, min_spacing: float = 0.0, rgb: bool = False
) -> _Points: ...
def extrema_sites(
    image: _Image, max_count: int = 0, min_spacing: float = 0.0, rgb: bool = False
) -> _Points: ...
def dominant_sites(
    image: _Image, a: int = 10, max_count: int = 0, min_spacing: float = 0.0, rgb: bool = False
) -> _Points: ...
def modal_intensity(image: _Image, rgb: bool = False) -> int: ...
def uniform_random(domain: _Domain, n: int, seed: int = 1) -> _Points: ...
def square_grid(domain: _Domain, spacing: float) -> _Points: ...
def hexagonal_lattice(domain: _Domain, spacing: float) -> _Points: ...
def jittered_grid(
    domain: _Domain, spacing: float, jitter: float = 1.0, seed: int = 1
) -> _Points: ...
def poisson_disk(
    domain: _Domain, radius: float, attempts: int = 30, seed: int = 1
) -> _Points: ...
def set_num_threads(n: int) -> None: ...
def lloyd(
    points: _Points,
    density: Density,
    max_iterations: int = 100,
    tolerance: float = 0.01,
    threads: int = 0,
) -> Tuple[_Points, Dict[str, npt.NDArray[np.float64]], bool]: ...
def centroid_sites(points: _Points, density: Density, steps: int = 1) -> _Points: ...
def energy(tessellation: Tessellation, density: Density) -> float: ...
def cell_moments(
    points: _Points, density: Density, threads: int = 0
) -> Tuple[npt.NDArray[np.float64], _Points, npt.NDArray[np.float64]]: ...
def ssim(a: _Image, b: _Image, full: bool = False, rgb: bool = False) -> Any: ...
def study(
    image: _Image,
    generators: Optional[Sequence[str]] = None,
    params: Sequence[Tuple[str, str]] = ...,
    sweep: Sequence[Tuple[str, str]] = ...,
    centroidal: Optional[str] = None,
    name: str = "",
    rgb: bool = False,
) -> List[Dict[str, Any]]: ...
def study_path(
    path: _Path,
    generators: Optional[Sequence[str]] = None,
    params: Sequence[Tuple[str, str]] = ...,
    sweep: Sequence[Tuple[str, str]] = ...,
    centroidal: Optional[str] = None,
    name: Optional[str] = None,
) -> List[Dict[str, Any]]: ...
def check_config(
    generators: Optional[Sequence[str]] = None,
    params: Sequence[Tuple[str, str]] = ...,
    sweep: Sequence[Tuple[str, str]] = ...,
    centroidal: Optional[str] = None,
) -> Tuple[List[str], List[str], List[int], int]: ...
def default_params() -> List[Dict[str, Any]]: ...
def generator_names() -> Tuple[List[str], List[str]]: ...
def version() -> str: ...
