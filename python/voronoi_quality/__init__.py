"""Quality of Voronoi tessellations of images (A-iyeh & Peters), for NumPy.

Images are NumPy ``uint8`` arrays ``(H, W)`` or ``(H, W, 3|4)`` (BGR(A) as ``cv2.imread`` gives
them; pass ``rgb=True`` for RGB(A)). A gray image whose rows are contiguous is read in place
through its row stride, so a slice ``img[10:200, 30:300]`` costs no copy; an array whose pixels
are not contiguous within a row (``img[:, ::2]``, a transposed or reversed array) is copied once
into a contiguous gray image; a colour image is converted to gray (OpenCV's ``BGR2GRAY``
weights, exactly) into a new buffer, which reads the colour rows in place.

Points are ``(N, 2)`` float64 arrays of ``(x, y)`` in the pixel convention of the library:
pixel column ``i``, row ``j`` is the unit square centred on ``(i, j)``, so a ``W x H`` image
covers ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``.

Every computation releases the GIL. Errors are raised as :class:`VoronoiQualityError`
subclasses (one per library error kind) carrying the library's message.
"""

from __future__ import annotations

from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._errors import (
    BufferTooSmallError,
    DecodeError,
    IndexOutOfRangeError,
    InternalError,
    InvalidArgumentError,
    IoError,
    NonFiniteError,
    NullPointerError,
    LimitExceededError,
    OutOfMemoryError,
    OutsideDomainError,
    SizeOverflowError,
    VoronoiQualityError,
)
from ._native import (
    Density,
    Tessellation,
    canny,
    canny_sites,
    cell_moments,
    centroid_sites,
    corner_harris,
    corner_min_eigen_val,
    dominant_sites,
    energy,
    extrema_sites,
    good_features_to_track,
    harris_maxima,
    keypoint_sites,
    load_image,
    modal_intensity,
    modal_sites,
    set_num_threads,
    ssim,
    to_gray,
)

__version__ = _native.version()

#: Every generator of the study, and the paper's four.
GENERATORS, PAPER_GENERATORS = (list(x) for x in _native.generator_names())

#: The histogram bins of the study rows.
BINS = 10

Domain = Union[Tuple[float, float, float, float], Sequence[float], np.ndarray]

__all__ = [
    "BINS",
    "GENERATORS",
    "PAPER_GENERATORS",
    "BufferTooSmallError",
    "DecodeError",
    "Density",
    "IndexOutOfRangeError",
    "InternalError",
    "InvalidArgumentError",
    "IoError",
    "NonFiniteError",
    "NullPointerError",
    "LimitExceededError",
    "OutOfMemoryError",
    "OutsideDomainError",
    "SizeOverflowError",
    "Tessellation",
    "VoronoiQualityError",
    "canny",
    "canny_sites",
    "cell_moments",
    "centroid_sites",
    "corner_harris",
    "corner_min_eigen_val",
    "default_params",
    "detect_keypoints",
    "domain_of",
    "dominant_sites",
    "energy",
    "extrema_sites",
    "good_features_to_track",
    "harris_maxima",
    "hexagonal_lattice",
    "jittered_grid",
    "keypoint_sites",
    "keypoints_to_cv2",
    "lloyd",
    "load_image",
    "modal_intensity",
    "modal_sites",
    "poisson_disk",
    "rect_for_image",
    "set_num_threads",
    "square_grid",
    "ssim",
    "study",
    "study_file",
    "study_frame",
    "tessellate",
    "to_gray",
    "uniform_random",
]


# ------------------------------------------------------------------------------------------
# Domains and points


def rect_for_image(width: int, height: int) -> Tuple[float, float, float, float]:
    """The domain ``(x_min, y_min, x_max, y_max)`` of a ``width x height`` image:
    ``(-0.5, -0.5, width - 0.5, height - 0.5)``."""
    return (-0.5, -0.5, width - 0.5, height - 0.5)


def domain_of(shape_or_domain: Any) -> Tuple[float, float, float, float]:
    """A domain rectangle from what the user has at hand:

    * an image array: its domain (``rect_for_image(W, H)``);
    * a shape ``(H, W)`` or ``(H, W, C)`` as NumPy gives it (``img.shape``): the same;
    * a rectangle ``(x_min, y_min, x_max, y_max)`` (4 numbers);
    * a :class:`Density`: its domain.
    """
    if isinstance(shape_or_domain, np.ndarray) and shape_or_domain.ndim >= 2:
        h, w = shape_or_domain.shape[:2]
        return rect_for_image(int(w), int(h))
    if isinstance(shape_or_domain, Density):
        return shape_or_domain.domain
    try:
        vals = tuple(shape_or_domain)
    except TypeError:
        raise InvalidArgumentError(
            f"expected an image, a shape (H, W) or a domain (x_min, y_min, x_max, y_max), "
            f"got {shape_or_domain!r}"
        ) from None
    if len(vals) in (2, 3):
        h, w = vals[0], vals[1]
        if int(h) != h or int(w) != w:
            raise InvalidArgumentError(f"a shape has integer sizes, got {vals!r}")
        return rect_for_image(int(w), int(h))
    if len(vals) == 4:
        return tuple(float(v) for v in vals)  # type: ignore[return-value]
    raise InvalidArgumentError(
        f"expected a shape (H, W) or a domain (x_min, y_min, x_max, y_max), got {vals!r}"
    )


def _points(points: Any) -> np.ndarray:
    """``points`` as an (N, 2) float64 array: float64 arrays are passed as they are (read in
    place when C-contiguous), integer and other float arrays or lists are converted."""
    if isinstance(points, np.ndarray) and points.dtype == np.float64:
        return points
    a = np.asarray(points)
    if a.dtype.kind not in "iuf":
        raise InvalidArgumentError(f"points must be numbers, got an array of dtype {a.dtype}")
    return a.astype(np.float64)


def tessellate(points: Any, shape_or_domain: Any, threads: int = 0) -> Tessellation:
    """The Voronoi tessellation of ``points`` (an (N, 2) array of ``(x, y)``) with every cell
    clipped to the domain (see :func:`domain_of`: an image, its ``shape``, or
    ``(x_min, y_min, x_max, y_max)``).

    The result's arrays (``areas``, ``perimeters``, ``quality``, ``on_border``, ``sites``,
    ``vertices``, ``offsets``, ``labels``, ``site_cell``) are read-only NumPy views of the
    tessellation's own buffers (no copy); each keeps the tessellation alive. Cells are numbered
    along a Hilbert curve: ``site_cell[k]`` is the cell of input site ``k``.

    ``threads``: 0 uses the library's thread pool (all cores), 1 the calling thread only.
    Raises :class:`NonFiniteError` (NaN/inf), :class:`OutsideDomainError`,
    :class:`InvalidArgumentError` (no site, a bad shape or domain).
    """
    return _native.tessellate(_points(points), domain_of(shape_or_domain), threads)


def lloyd(
    points: Any,
    density: Density,
    max_iterations: int = 100,
    tolerance: float = 0.01,
    threads: int = 0,
) -> Tuple[np.ndarray, Dict[str, np.ndarray], bool]:
    """Lloyd's algorithm under ``density``: each iteration moves every site to the centroid of
    its cell. Returns ``(sites, steps, converged)``: the final sites (one per distinct input
    site, in order of first appearance), per-iteration arrays ``steps["energy"]``,
    ``steps["q_all"]``, ``steps["max_move"]``, and whether the last move was below
    ``tolerance`` pixels."""
    return _native.lloyd(_points(points), density, max_iterations, tolerance, threads)


def uniform_random(shape_or_domain: Any, n: int, seed: int = 1) -> np.ndarray:
    """``n`` uniform random sites in the domain (SplitMix64 from ``seed``, the same on every
    platform)."""
    return _native.uniform_random(domain_of(shape_or_domain), n, seed)


def square_grid(shape_or_domain: Any, spacing: float) -> np.ndarray:
    """A square grid of the given spacing, centred in the domain, row-major."""
    return _native.square_grid(domain_of(shape_or_domain), spacing)


def hexagonal_lattice(shape_or_domain: Any, spacing: float) -> np.ndarray:
    """A hexagonal lattice with nearest-neighbour distance ``spacing``, centred in the
    domain."""
    return _native.hexagonal_lattice(domain_of(shape_or_domain), spacing)


def jittered_grid(
    shape_or_domain: Any, spacing: float, jitter: float = 1.0, seed: int = 1
) -> np.ndarray:
    """One site per grid cell of about ``spacing`` pixels, displaced from the cell centre by
    up to ``jitter / 2`` cell sizes (``jitter`` in [0, 1])."""
    return _native.jittered_grid(domain_of(shape_or_domain), spacing, jitter, seed)


def poisson_disk(
    shape_or_domain: Any, radius: float, attempts: int = 30, seed: int = 1
) -> np.ndarray:
    """Poisson-disk sites (Bridson) at least ``radius`` apart."""
    return _native.poisson_disk(domain_of(shape_or_domain), radius, attempts, seed)


# ------------------------------------------------------------------------------------------
# Keypoints

#: The dtype of :func:`detect_keypoints`' records.
KEYPOINT_DTYPE = np.dtype(
    [
        ("x", "f8"),
        ("y", "f8"),
        ("sigma", "f8"),
        ("size", "f8"),
        ("angle", "f8"),
        ("response", "f8"),
        ("octave", "i4"),
        ("layer", "i4"),
        ("packed_octave", "i4"),
    ]
)


def detect_keypoints(
    image: np.ndarray,
    n_features: int = 0,
    n_octave_layers: int = 3,
    contrast_threshold: float = 0.04,
    edge_threshold: float = 10.0,
    sigma: float = 1.6,
    upsample: bool = True,
    rgb: bool = False,
    orientations: bool = True,
) -> np.ndarray:
    """DoG keypoints as OpenCV's ``cv2.SIFT_create(n_features, n_octave_layers,
    contrast_threshold, edge_threshold, sigma).detect`` finds them, as a structured array of
    :data:`KEYPOINT_DTYPE` sorted by x, y, size: ``x``, ``y`` (the library's pixel convention),
    ``sigma`` (= size / 2), ``size`` (OpenCV's ``KeyPoint.size``), ``angle`` (OpenCV's
    ``KeyPoint.angle``, degrees; a keypoint appears once per dominant orientation as in OpenCV,
    and ``n_features`` counts those repetitions; with ``orientations=False`` each location and
    scale appears once with angle -1), ``response`` (OpenCV's ``KeyPoint.response``),
    ``octave`` (OpenCV's numbering, -1 for the upsampled first octave), ``layer`` and
    ``packed_octave`` (OpenCV's packed ``KeyPoint.octave``).

    With ``upsample`` (OpenCV's default), OpenCV's ``KeyPoint.pt`` is ``(x + 0.25, y + 0.25)``
    (see :func:`keypoints_to_cv2`)."""
    d = _native.detect_keypoints(
        image, n_features, n_octave_layers, contrast_threshold, edge_threshold, sigma,
        upsample, rgb, orientations,
    )
    out = np.empty(len(d["x"]), dtype=KEYPOINT_DTYPE)
    for k in ("x", "y", "sigma", "size", "angle", "response", "octave", "layer", "packed_octave"):
        out[k] = d[k]
    return out


def keypoints_to_cv2(keypoints: np.ndarray, upsample: bool = True) -> list:
    """The keypoints of :func:`detect_keypoints` as a list of ``cv2.KeyPoint`` (needs OpenCV),
    their ``pt`` in OpenCV's convention (shifted by +0.25 with ``upsample``), ``angle`` and
    OpenCV's packed ``octave`` (``packed_octave``)."""
    import cv2  # noqa: PLC0415

    shift = 0.25 if upsample else 0.0
    return [
        cv2.KeyPoint(
            float(k["x"] + shift), float(k["y"] + shift), float(k["size"]), float(k["angle"]),
            float(k["response"]), int(k["packed_octave"]),
        )
        for k in keypoints
    ]


# ------------------------------------------------------------------------------------------
# The study


def default_params() -> List[Dict[str, Any]]:
    """Every study parameter by dotted name (``voronoi_quality::study::PARAMS``): a list of
    dicts ``{"name", "default", "accepts", "doc"}``, grouped by section (corner, harris, edge,
    keypoint, dominant, modal, extrema, random, grid, hex, poisson, lloyd)."""
    return _native.default_params()


def _text(v: Any) -> str:
    """A parameter value in the text form the library parses."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple, np.ndarray)):
        return ",".join(_text(x) for x in v)
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def _config_args(
    generators: Any = None,
    params: Optional[Mapping[str, Any]] = None,
    sweep: Optional[Mapping[str, Any]] = None,
    centroidal: Any = None,
) -> Dict[str, Any]:
    if isinstance(generators, str):
        g = generators.strip().lower()
        generators = PAPER_GENERATORS if g == "paper" else [s for s in g.split(",") if s]
    elif generators is not None:
        generators = [str(g) for g in generators]
    p = [(str(k), _text(v)) for k, v in (params or {}).items()]
    s = []
    for k, v in (sweep or {}).items():
        if isinstance(v, str):
            s.append((str(k), v))
        else:
            s.append((str(k), ",".join(_text(x) for x in v)))
    if centroidal is not None:
        if isinstance(centroidal, (int, np.integer)):
            centroidal = [int(centroidal)]
        centroidal = _text(list(centroidal)) if not isinstance(centroidal, str) else centroidal
    return {"generators": generators, "params": p, "sweep": s, "centroidal": centroidal}


def study(
    image: np.ndarray,
    generators: Any = None,
    params: Optional[Mapping[str, Any]] = None,
    sweep: Optional[Mapping[str, Sequence[Any]]] = None,
    centroidal: Any = None,
    name: str = "",
    rgb: bool = False,
) -> List[Dict[str, Any]]:
    """The paper's experiment on one image (``voronoi_quality::study::study_config``): every
    generator's sites, their tessellation and quality summary, and those of the centroid sites
    after each Lloyd count, at every point of the sweep.

    * ``generators``: names (``GENERATORS``), ``"all"``, ``"paper"`` (the default: corner,
      edge, dominant, keypoint) or a comma-separated string;
    * ``params``: ``{"edge.low": 30, "dominant.a": 20, ...}`` (see :func:`default_params`);
    * ``sweep``: ``{"corner.min_distance": [1, 5, 10], ...}``: one row per grid point;
    * ``centroidal``: Lloyd counts, e.g. ``[0, 1, 3]`` (the ``lloyd.steps`` parameter; default
      one step); 0 alone gives only the generators' own sites.

    Returns one dict per row, with the fields of ``vq study``'s summary.csv: ``image``,
    ``generator``, ``point`` (sweep index), the swept parameters by dotted name,
    ``centroidal_steps``, ``sites``, ``cells``, ``q_all``, ``interior_q_all``, ``min``, ``max``,
    ``std_dev``, ``energy``, ``lloyd_steps_energy`` (list), ``histogram`` (list of
    :data:`BINS` counts), ``note``, ``error`` (message or None) and ``error_kind``. A generator
    that fails on the image gives rows with ``error`` set (never an exception); a bad
    configuration raises :class:`InvalidArgumentError`.
    """
    a = _config_args(generators, params, sweep, centroidal)
    return _native.study(image, a["generators"], a["params"], a["sweep"], a["centroidal"], name, rgb)


def study_file(
    path: Any,
    generators: Any = None,
    params: Optional[Mapping[str, Any]] = None,
    sweep: Optional[Mapping[str, Sequence[Any]]] = None,
    centroidal: Any = None,
    name: Optional[str] = None,
) -> List[Dict[str, Any]]:
    """:func:`study` of an image file read by the library's loader (PNG, JPEG, PNM, TIFF, BMP,
    WebP; colour converted with OpenCV's weights). A file that cannot be read gives one row per
    generator, sweep point and Lloyd count with the error (``error_kind`` ``"io"`` or
    ``"decode"``), as ``vq study`` does; only a bad configuration raises. ``name`` (default:
    the path) fills the ``image`` field. This is the per-image function the distributed
    studies map over (:mod:`voronoi_quality.dask`)."""
    a = _config_args(generators, params, sweep, centroidal)
    return _native.study_path(
        str(path), a["generators"], a["params"], a["sweep"], a["centroidal"], name
    )


def rows_to_frame(rows: Iterable[Mapping[str, Any]]):
    """Study rows as a ``pandas.DataFrame``, the histogram spread over ``hist_0`` ...
    ``hist_9`` columns and ``lloyd_steps_energy`` as a space-separated string, as in
    summary.csv (needs pandas)."""
    import pandas as pd  # noqa: PLC0415

    flat = []
    for r in rows:
        r = dict(r)
        hist = r.pop("histogram")
        r["lloyd_steps_energy"] = " ".join(repr(float(e)) for e in r["lloyd_steps_energy"])
        for k in range(BINS):
            r[f"hist_{k}"] = int(hist[k]) if k < len(hist) else 0
        flat.append(r)
    return pd.DataFrame(flat)


def study_frame(image: np.ndarray, *args: Any, **kwargs: Any):
    """:func:`study` as a ``pandas.DataFrame`` (see :func:`rows_to_frame`; needs pandas)."""
    return rows_to_frame(study(image, *args, **kwargs))
