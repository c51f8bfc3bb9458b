"""The study over 40 images on a dask.distributed LocalCluster of two worker processes, one
file corrupt: one partition (and Parquet file) per image, the corrupt one as rows with an
error, the others equal to the plain per-image study."""

import math
import os
import shutil
import sys
import time

import pytest

import voronoi_quality as vq

from conftest import IMAGES

distributed = pytest.importorskip("distributed")
pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def image_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("images")
    paths = []
    for k in range(40):
        src = IMAGES[k % len(IMAGES)]
        dst = d / f"img{k:02d}_{src.name}"
        shutil.copy(src, dst)
        paths.append(dst)
    # One corrupt file: a PNG cut short.
    bad = paths[17]
    data = bad.read_bytes()
    bad.write_bytes(data[: len(data) // 3])
    return d, paths, bad


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_dask_study_on_a_local_cluster(image_dir, client, tmp_path, figures):
    import voronoi_quality.dask as vqd

    d, paths, bad = image_dir
    out = tmp_path / "rows.parquet"
    kw = dict(generators=["corner", "edge"], params={"edge.low": 30}, centroidal=[0, 1])
    t0 = time.perf_counter()
    lazy = vqd.study(str(d / "*.png"), client=client, **kw)
    assert lazy.npartitions == 40
    df = vqd.study(str(d / "*.png"), client=client, out=out, **kw)
    dt = time.perf_counter() - t0
    files = [f for f in os.listdir(out) if f.endswith(".parquet")]
    assert len(files) == 40
    frame = df.compute()
    assert len(frame) == 40 * 2 * 2
    assert frame["image"].nunique() == 40
    per_image = frame.groupby("image")
    assert (per_image.size() == 4).all()
    errors = frame[frame["error"].notna()]
    assert set(errors["image"]) == {str(bad)}
    assert len(errors) == 4 and set(errors["error_kind"]) == {"decode"}
    good = frame[frame["image"] == str(paths[0])].sort_values(["generator", "centroidal_steps"])
    ref = sorted(vq.study_file(paths[0], **kw), key=lambda r: (r["generator"], r["centroidal_steps"]))
    for (_, a), b in zip(good.iterrows(), ref):
        assert a["sites"] == b["sites"] and a["cells"] == b["cells"]
        assert a["q_all"] == b["q_all"] and a["hist_3"] == b["histogram"][3]
    # The tasks ran on the workers (two processes).
    who = client.run(os.getpid)
    assert len(who) == 2 and os.getpid() not in who.values()
    figures(f"dask: 40 images (1 corrupt) on LocalCluster(2 processes): {len(frame)} rows, "
            f"{len(files)} parquet files, {dt:.2f} s including the Parquet write")


def test_dask_study_sweep_and_lazy_frame(image_dir, client):
    import voronoi_quality.dask as vqd

    d, paths, bad = image_dir
    df = vqd.study([paths[0], bad], generators=["corner"], sweep={"corner.min_distance": [1, 10]},
                   centroidal=[0], malloc_tuning=True)
    frame = df.compute()
    if sys.platform.startswith("linux"):
        assert all(client.run(vqd.tune_malloc).values())
    assert list(frame["corner.min_distance"]) == [1.0, 10.0, 1.0, 10.0]
    assert frame["error"].isna().sum() == 2
    grouped = vqd.study(paths[:5], generators=["grid"], centroidal=[0], partition_size=2)
    assert grouped.npartitions == 3
    assert list(grouped.compute()["image"]) == [str(p) for p in paths[:5]]
    with pytest.raises(vq.InvalidArgumentError):
        vqd.study([paths[0]], params={"nope.x": 1})
