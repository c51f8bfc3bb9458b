"""The study, its parameters and sweeps, and the other entry points (Lloyd, SSIM, patterns)."""

import math

import cv2
import numpy as np
import pytest

import voronoi_quality as vq

from conftest import DATA, IMAGES

FIELDS = [
    "image", "generator", "point", "centroidal_steps", "sites", "cells", "q_all",
    "interior_q_all", "min", "max", "std_dev", "energy", "lloyd_steps_energy", "histogram",
    "note", "error", "error_kind",
]


def test_default_params_cover_every_parameter():
    ps = vq.default_params()
    names = [p["name"] for p in ps]
    assert len(names) == len(set(names)) >= 39
    d = {p["name"]: p for p in ps}
    assert d["edge.low"]["default"] == 50.0 and d["edge.high"]["default"] == 150.0
    assert d["corner.use_harris"]["default"] is False
    assert d["lloyd.steps"]["default"] == [1]
    assert d["lloyd.density"]["default"] == "intensity"
    assert d["corner.gradient_size"]["accepts"] == "one of 3, 5, 7"
    assert all(p["doc"] for p in ps)


def test_study_with_params_sweep_and_lloyd_counts():
    img = cv2.imread(str(DATA / "astronaut_face_181x241.png"))
    rows = vq.study(
        img,
        generators=["corner", "edge", "dominant"],
        params={"edge.low": 30, "dominant.a": 20},
        sweep={"corner.min_distance": [1, 10]},
        centroidal=[0, 1, 3],
        name="face",
    )
    assert len(rows) == 3 * 2 * 3
    for r in rows:
        assert set(FIELDS) <= set(r), set(FIELDS) - set(r)
        assert r["image"] == "face"
        assert r["corner.min_distance"] in (1.0, 10.0)
        assert r["error"] is None
        assert sum(r["histogram"]) == r["cells"]
        assert r["min"] <= r["q_all"] <= r["max"]
        assert len(r["lloyd_steps_energy"]) == r["centroidal_steps"]
    c = [r for r in rows if r["generator"] == "corner" and r["centroidal_steps"] == 0]
    assert c[0]["sites"] > c[1]["sites"]
    assert "M = " in [r for r in rows if r["generator"] == "dominant"][0]["note"]
    # The same as the plain corner sites of the generator function.
    g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    corners = vq.good_features_to_track(g)
    assert c[0]["sites"] == len(corners)
    assert c[0]["q_all"] == vq.tessellate(corners, g.shape).q_all


def test_study_of_an_array_equals_the_study_of_its_file():
    path = DATA / "coins.png"
    a = vq.study(cv2.imread(str(path), cv2.IMREAD_UNCHANGED), name=str(path))
    b = vq.study_file(path)
    strip = lambda rows: [{k: v for k, v in r.items() if not (isinstance(v, float) and math.isnan(v))} for r in rows]
    assert strip(a) == strip(b)


def test_failing_generators_give_rows():
    rows = vq.study(np.full((10, 10), 40, np.uint8), generators=["keypoint", "corner", "grid"])
    assert len(rows) == 6
    assert "too small" in rows[0]["error"] and rows[0]["error_kind"] == "invalid_argument"
    assert rows[2]["sites"] == 0 and "no site" in rows[2]["note"]


def test_study_frame():
    pd = pytest.importorskip("pandas")
    df = vq.study_frame(vq.load_image(IMAGES[0]), generators="corner,edge", centroidal=[0, 1])
    assert isinstance(df, pd.DataFrame) and len(df) == 4
    assert [f"hist_{k}" for k in range(10)] == [c for c in df.columns if c.startswith("hist_")]
    assert (df[[f"hist_{k}" for k in range(10)]].sum(axis=1) == df.cells).all()


def test_generators_and_patterns():
    g = vq.load_image(DATA / "camera.png")
    assert len(vq.harris_maxima(g)) > 0
    assert vq.corner_min_eigen_val(g).shape == g.shape
    assert len(vq.canny_sites(g, thinning="at_most", thinning_value=100)) == 100
    m = vq.modal_intensity(g)
    modal = vq.modal_sites(g)
    assert all(g[int(y), int(x)] == m for x, y in modal[:50])
    assert len(vq.modal_sites(g, max_count=10)) == 10
    ex = vq.extrema_sites(g)
    assert set(g[ex[:, 1].astype(int), ex[:, 0].astype(int)]) == {g.min(), g.max()}
    assert len(vq.dominant_sites(g, a=10)) > 0
    assert len(vq.keypoint_sites(g)) > 0
    assert len(vq.uniform_random(g, 100, seed=3)) == 100
    np.testing.assert_array_equal(vq.uniform_random(g, 10, 3), vq.uniform_random(g, 10, 3))
    assert len(vq.hexagonal_lattice((100, 100), 10)) > 50
    assert len(vq.jittered_grid((100, 100), 10, 0.5, 2)) == 100
    p = vq.poisson_disk((100, 100), 8)
    d = np.sqrt(((p[:, None] - p[None]) ** 2).sum(-1)) + np.eye(len(p)) * 1e9
    assert d.min() >= 8 - 1e-9


def test_lloyd_and_density():
    g = vq.load_image(DATA / "astronaut_face_181x241.png")
    d = vq.Density.intensity(g)
    assert d.width == 181 and d.height == 241
    assert d.total_mass == pytest.approx(np.maximum(g, 1).astype(float).sum())
    # A slice (rows strided) gives the density of the slice.
    ds = vq.Density.intensity(g[10:100, 20:120])
    assert ds.total_mass == pytest.approx(np.maximum(g[10:100, 20:120], 1).astype(float).sum())
    pts = vq.good_features_to_track(g)
    sites, steps, converged = vq.lloyd(pts, d, max_iterations=5, tolerance=0)
    assert len(steps["energy"]) == 5 and not converged
    assert np.all(np.diff(steps["energy"]) <= 1e-9 * steps["energy"][0])
    c1 = vq.centroid_sites(pts, d, steps=5)
    np.testing.assert_array_equal(c1, sites)
    t = vq.tessellate(pts, d)
    assert vq.energy(t, d) == pytest.approx(steps["energy"][0], rel=1e-12)
    mass, cen, en = vq.cell_moments(pts, d)
    assert mass.sum() == pytest.approx(d.total_mass, rel=1e-12)
    f = vq.Density.from_array(g.astype(np.float32), floor=1.0)
    assert f.total_mass == pytest.approx(d.total_mass)


def test_ssim():
    a = vq.load_image(DATA / "camera.png")
    assert vq.ssim(a, a) == pytest.approx(1.0)
    b = cv2.GaussianBlur(a, (5, 5), 1.5)
    s, m = vq.ssim(a, b, full=True)
    assert 0 < s < 1 and m.shape == a.shape
    try:
        from skimage.metrics import structural_similarity
    except ImportError:
        return
    assert s == pytest.approx(structural_similarity(a, b, data_range=255), abs=1e-9)
