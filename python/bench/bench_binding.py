"""Benchmarks of the Python binding (not run in CI).

1. The overhead of the binding: tessellate of 1M uniform random points from NumPy against the
   same tessellation timed inside Rust by `vq tessellate --random N` (its `time` line is
   `Tessellation::new`; the same SplitMix64 sites), alternating the two, best of --repeat.
2. The study over --images 512x512 images (copies of the 512x512 PNGs of tests/data/):
   a plain Python loop calling study_file per image, and voronoi_quality.dask.study on a
   LocalCluster of 1 and 2 worker processes (one thread each). The library parallelises each
   image over all cores itself (rayon) where it can; the Dask workers run with
   RAYON_NUM_THREADS=1 (one core per worker, the layout of a cluster), with the defaults (one
   image per partition) and with 10 images per partition and malloc_tuning=True; the loop
   with both thread settings.

Run from the repository root after installing the package (python/run_tests.sh does), e.g.
    python python/bench/bench_binding.py --vq target/release/vq
"""

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import voronoi_quality as vq

REPO = Path(__file__).resolve().parents[2]


def load():
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def bench_tessellate(vq_bin, n, repeat):
    domain = (0.0, 0.0, 3840.0, 2160.0)  # vq tessellate --random's default domain
    pts = vq.uniform_random(domain, n, seed=1)
    py_times, rust_times = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        t = vq.tessellate(pts, domain)
        py_times.append(time.perf_counter() - t0)
        q_py = t.q_all
        del t
        out = subprocess.run(
            [vq_bin, "tessellate", "--random", str(n), "--seed", "1"],
            check=True, capture_output=True, text=True,
        ).stdout
        rust_times.append(float(re.search(r"time\s+([\d.]+) ms", out).group(1)) / 1e3)
        q_rust = float(re.search(r"q_all\s+([\d.]+)", out).group(1))
    assert abs(q_py - q_rust) < 1e-8, (q_py, q_rust)
    py, rust = min(py_times), min(rust_times)
    print(f"tessellate {n} points: NumPy -> Rust {py:.3f} s, Rust alone (vq) {rust:.3f} s, "
          f"overhead {100 * (py / rust - 1):+.1f}% (best of {repeat}; medians "
          f"{np.median(py_times):.3f} / {np.median(rust_times):.3f} s)")


def make_images(d, count):
    srcs = []
    for p in sorted((REPO / "tests" / "data").glob("*.png")):
        if vq.load_image(p).shape == (512, 512):
            srcs.append(p)
    paths = []
    for k in range(count):
        dst = Path(d) / f"img{k:03d}.png"
        shutil.copy(srcs[k % len(srcs)], dst)
        paths.append(str(dst))
    return paths, [s.name for s in srcs]


def loop(paths, kw, rayon_threads=None):
    env = dict(os.environ)
    if rayon_threads:
        env["RAYON_NUM_THREADS"] = str(rayon_threads)
    code = (
        "import sys, time, json, voronoi_quality as vq\n"
        "paths, kw = json.loads(sys.argv[1]), json.loads(sys.argv[2])\n"
        "t0 = time.perf_counter(); n = 0\n"
        "for p in paths: n += len(vq.study_file(p, **kw))\n"
        "print(time.perf_counter() - t0, n)\n"
    )
    import json

    out = subprocess.run([sys.executable, "-c", code, json.dumps(paths), json.dumps(kw)],
                         check=True, capture_output=True, text=True, env=env).stdout.split()
    return float(out[0]), int(out[1])


def dask_run(pattern, kw, workers, rayon_threads, malloc_tuning=False, partition_size=1):
    from distributed import Client, LocalCluster

    import voronoi_quality.dask as vqd

    env = {"RAYON_NUM_THREADS": str(rayon_threads)} if rayon_threads else {}
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None, env=env) as cluster, Client(cluster) as client:
        client.run(lambda: __import__("voronoi_quality"))  # workers warm
        t0 = time.perf_counter()
        n = len(vqd.study(pattern, client=client, malloc_tuning=malloc_tuning,
                           partition_size=partition_size, **kw).compute())
        return time.perf_counter() - t0, n


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vq", default=str(REPO / "target" / "release" / "vq"))
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--images", type=int, default=200)
    ap.add_argument("--skip-tessellate", action="store_true")
    ap.add_argument("--skip-study", action="store_true")
    a = ap.parse_args()
    print(f"cpus {os.cpu_count()}, load average at start {load():.2f}")
    if not a.skip_tessellate:
        bench_tessellate(a.vq, a.points, a.repeat)
    if a.skip_study:
        return
    kw = {}  # the paper's four generators, one Lloyd step: the default study
    with tempfile.TemporaryDirectory() as d:
        paths, srcs = make_images(d, a.images)
        print(f"study of {a.images} 512x512 images (copies of {', '.join(srcs)}), "
              f"paper generators + 1 Lloyd step; load {load():.2f}")
        for label, fn in [
            ("plain loop, library on all cores", lambda: loop(paths, kw)),
            ("plain loop, RAYON_NUM_THREADS=1", lambda: loop(paths, kw, 1)),
            ("dask 1 worker, defaults", lambda: dask_run(f"{d}/*.png", kw, 1, 1)),
            ("dask 2 workers, defaults", lambda: dask_run(f"{d}/*.png", kw, 2, 1)),
            ("dask 1 worker, 10 per partition, tuned", lambda: dask_run(f"{d}/*.png", kw, 1, 1, True, 10)),
            ("dask 2 workers, 10 per partition, tuned", lambda: dask_run(f"{d}/*.png", kw, 2, 1, True, 10)),
        ]:
            dt, rows = fn()
            print(f"  {label:40s} {dt:7.2f} s  {a.images / dt:6.2f} images/s  ({rows} rows, load {load():.2f})")


if __name__ == "__main__":
    main()
