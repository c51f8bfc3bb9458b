"""The study over image collections on Dask (``dask.distributed`` clusters included).

Each task receives only file paths, reads its own images with the library's loader
(:func:`voronoi_quality.study_file`) and returns their rows; a file that cannot be read or
studied gives rows with ``error`` set, so a task never fails because of an image. The result
is a ``dask.dataframe`` with one partition per ``partition_size`` images and the columns of
summary.csv (see :func:`voronoi_quality.rows_to_frame`)::

    from dask.distributed import Client, LocalCluster
    import voronoi_quality.dask as vqd

    client = Client(LocalCluster(n_workers=2, threads_per_worker=1))
    df = vqd.study("images/*.png", client=client, out="rows.parquet",
                   generators=["corner", "edge"], centroidal=[0, 1])
    print(df.groupby(["generator", "centroidal_steps"]).q_all.mean().compute())

The workers need ``voronoi_quality`` installed and the files at the same paths (a shared
file system). Relative paths are made absolute on the client; the ``image`` column keeps the
path as given.
"""

from __future__ import annotations

import ctypes
import glob as _glob
import os
import sys
from typing import Any, Dict, Iterable, List, Optional, Sequence, Union

import numpy as np

from . import BINS, _config_args, _native, rows_to_frame

__all__ = ["study", "expand_paths", "study_paths_frame", "tune_malloc", "IMAGE_EXTENSIONS"]

#: The file extensions a directory is searched for.
IMAGE_EXTENSIONS = (
    ".png", ".jpg", ".jpeg", ".pgm", ".ppm", ".pbm", ".pnm", ".pam", ".tif", ".tiff", ".bmp",
    ".webp",
)

_FLOATS = ["q_all", "interior_q_all", "min", "max", "std_dev", "energy"]
_INTS = ["point", "centroidal_steps", "sites", "cells"]
_STRINGS = ["image", "generator", "lloyd_steps_energy", "note", "error", "error_kind"]


def expand_paths(paths_or_glob: Union[str, os.PathLike, Iterable[Any]]) -> List[str]:
    """The files of a glob pattern (``"data/**/*.png"``, sorted), a directory (its image files,
    recursively, sorted), one file, or an iterable of paths (kept in order)."""
    if isinstance(paths_or_glob, (str, os.PathLike)):
        p = os.fspath(paths_or_glob)
        if any(c in p for c in "*?["):
            return sorted(_glob.glob(p, recursive=True))
        if os.path.isdir(p):
            out = []
            for root, _dirs, files in os.walk(p):
                out += [
                    os.path.join(root, f)
                    for f in files
                    if f.lower().endswith(IMAGE_EXTENSIONS)
                ]
            return sorted(out)
        return [p]
    return [os.fspath(x) for x in paths_or_glob]


def _columns(swept: Sequence[str]) -> List[str]:
    return (
        ["image", "generator", "point", *swept, "centroidal_steps", "sites", "cells"]
        + _FLOATS
        + ["lloyd_steps_energy"]
        + [f"hist_{k}" for k in range(BINS)]
        + ["note", "error", "error_kind"]
    )


def _swept_dtypes(swept: Sequence[str]) -> Dict[str, Any]:
    defaults = {p["name"]: p["default"] for p in _native.default_params()}
    out: Dict[str, Any] = {}
    for name in swept:
        d = defaults[name]
        if isinstance(d, bool):
            out[name] = np.dtype(bool)
        elif isinstance(d, int):
            out[name] = np.dtype("int64")
        elif isinstance(d, float):
            out[name] = np.dtype("float64")
        else:
            out[name] = np.dtype(object)
    return out


def _dtypes(swept: Sequence[str]) -> Dict[str, Any]:
    dt: Dict[str, Any] = {c: np.dtype(object) for c in _STRINGS}
    dt.update({c: np.dtype("int64") for c in _INTS})
    dt.update({c: np.dtype("float64") for c in _FLOATS})
    dt.update({f"hist_{k}": np.dtype("int64") for k in range(BINS)})
    dt.update(_swept_dtypes(swept))
    return dt


def _typed(df, swept: Sequence[str]):
    """``df`` with exactly the columns and dtypes of the meta."""
    import pandas as pd  # noqa: PLC0415

    cols = _columns(swept)
    dt = _dtypes(swept)
    if df.empty:
        return pd.DataFrame({c: pd.Series([], dtype=dt[c]) for c in cols})
    for c in swept:
        if dt[c] == np.dtype(object):
            df[c] = [v if isinstance(v, str) else ",".join(str(x) for x in v) for v in df[c]]
    df = df.reindex(columns=cols)
    for c in _STRINGS:
        df[c] = df[c].astype(object).where(df[c].notna(), None)
    return df.astype({c: dt[c] for c in cols if dt[c] != np.dtype(object)})


def _fallback_rows(path: str, config: Dict[str, Any], e: BaseException) -> List[Dict[str, Any]]:
    """Rows with the error for an image whose study raised in Python (not expected: the
    native study turns image errors into rows)."""
    gens, swept, counts, npoints = _native.check_config(**config)
    rows = []
    for g in gens:
        for p in range(npoints):
            for k in [0, *counts]:
                r = {
                    "image": path, "generator": g, "point": p, "centroidal_steps": k,
                    "sites": 0, "cells": 0, "lloyd_steps_energy": [],
                    "histogram": [0] * BINS, "note": None,
                    "error": f"{type(e).__name__}: {e}",
                    "error_kind": getattr(e, "kind", "internal"),
                }
                r.update({f: float("nan") for f in _FLOATS})
                rows.append(r)
    return rows


_MALLOC_TUNED = False


def tune_malloc() -> bool:
    """Makes glibc's malloc keep large freed blocks in the process (``mallopt``:
    ``M_MMAP_THRESHOLD`` 64 MiB, ``M_TRIM_THRESHOLD`` 256 MiB), once per process; returns
    whether it did. Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536``, which
    also fixes the mmap threshold at 128 KiB: every image buffer is then mapped and unmapped
    again, thousands of page faults per image (measured: about 5600 instead of 40 per 512x512
    image, 10% more CPU time). The price: a worker keeps up to a few hundred MiB of freed memory
    for reuse instead of returning it to the system at once."""
    global _MALLOC_TUNED
    if _MALLOC_TUNED:
        return True
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    ok = mallopt(-3, 64 << 20) == 1 and mallopt(-1, 256 << 20) == 1
    _MALLOC_TUNED = ok
    return ok


def study_paths_frame(
    paths: Sequence[Any],
    config: Dict[str, Any],
    swept: Sequence[str],
    malloc_tuning: bool = False,
):
    """The rows of ``paths`` as one pandas DataFrame: the task of one partition. ``paths`` are
    ``(path to read, name for the image column)`` pairs or plain paths."""
    if malloc_tuning:
        tune_malloc()
    rows: List[Dict[str, Any]] = []
    for item in paths:
        path, name = (item, item) if isinstance(item, str) else item
        try:
            rows += _native.study_path(path, name=name, **config)
        except Exception as e:  # noqa: BLE001 -- a task never fails because of an image
            rows += _fallback_rows(name, config, e)
    return _typed(rows_to_frame(rows), swept)


def study(
    paths_or_glob: Union[str, os.PathLike, Iterable[Any]],
    client: Any = None,
    out: Optional[Union[str, os.PathLike]] = None,
    generators: Any = None,
    params: Optional[Dict[str, Any]] = None,
    sweep: Optional[Dict[str, Sequence[Any]]] = None,
    centroidal: Any = None,
    partition_size: int = 1,
    malloc_tuning: bool = False,
    **to_parquet_kwargs: Any,
):
    """The study of every image of ``paths_or_glob`` (see :func:`expand_paths`) as a
    ``dask.dataframe.DataFrame`` with one partition per ``partition_size`` images.

    ``generators``, ``params``, ``sweep`` and ``centroidal`` are those of
    :func:`voronoi_quality.study`; the configuration is checked here, before any task runs
    (a bad parameter raises :class:`voronoi_quality.InvalidArgumentError`).

    ``client``: a ``dask.distributed.Client`` to compute with (default: Dask's current
    scheduler, which is the most recent ``Client`` when there is one). ``out``: write the rows
    to this Parquet dataset (``to_parquet``; one file per partition; extra keyword arguments go
    to ``to_parquet``) and return the frame read back from it, so that using it does not run
    the study again. Without ``out`` the frame is lazy: nothing runs until it is computed.

    ``partition_size``: images per task and partition; 10 or more saves Dask's per-task
    overhead (some 20 ms) on large collections.

    ``malloc_tuning``: call :func:`tune_malloc` in each worker process first (recommended on
    workers dedicated to the study: 10-25% less CPU time per image under Dask's default
    ``MALLOC_TRIM_THRESHOLD_``).
    """
    import dask.dataframe as dd  # noqa: PLC0415

    config = _config_args(generators, params, sweep, centroidal)
    _gens, swept, _counts, _npoints = _native.check_config(**config)
    swept = list(swept)
    paths = expand_paths(paths_or_glob)
    if not paths:
        raise FileNotFoundError(f"no image matches {paths_or_glob!r}")
    if partition_size < 1:
        raise ValueError("partition_size must be at least 1")
    items = [(os.path.abspath(p), p) for p in paths]
    batches = [items[k : k + partition_size] for k in range(0, len(items), partition_size)]
    meta = _typed(rows_to_frame([]), swept)
    ddf = dd.from_map(
        study_paths_frame,
        batches,
        config=config,
        swept=swept,
        malloc_tuning=malloc_tuning,
        meta=meta,
        enforce_metadata=False,
        label="voronoi-quality-study",
    )
    if out is None:
        return ddf
    import pyarrow as pa  # noqa: PLC0415

    schema = {c: pa.string() for c in _STRINGS}
    schema.update({c: pa.string() for c, t in _swept_dtypes(swept).items() if t == object})
    kw: Dict[str, Any] = {"write_index": False, "schema": schema}
    if client is not None:
        kw["compute_kwargs"] = {"scheduler": client}
    kw.update(to_parquet_kwargs)
    ddf.to_parquet(os.fspath(out), **kw)
    return dd.read_parquet(os.fspath(out))
