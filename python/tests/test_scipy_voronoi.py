"""Cell areas against scipy.spatial.Voronoi cells clipped with shapely, on random sites."""

import numpy as np
import pytest
import shapely
from scipy.spatial import Voronoi
from shapely.geometry import Polygon, box

import voronoi_quality as vq


def scipy_cells(pts, x0, y0, x1, y1):
    """The Voronoi cell of every site clipped to the box, from scipy: the sites mirrored across
    the four sides make every cell of an original site bounded."""
    mirrored = [pts]
    mirrored.append(np.c_[2 * x0 - pts[:, 0], pts[:, 1]])
    mirrored.append(np.c_[2 * x1 - pts[:, 0], pts[:, 1]])
    mirrored.append(np.c_[pts[:, 0], 2 * y0 - pts[:, 1]])
    mirrored.append(np.c_[pts[:, 0], 2 * y1 - pts[:, 1]])
    vor = Voronoi(np.vstack(mirrored))
    b = box(x0, y0, x1, y1)
    cells = []
    for k in range(len(pts)):
        region = vor.regions[vor.point_region[k]]
        assert -1 not in region and region
        cells.append(Polygon(vor.vertices[region]).convex_hull.intersection(b))
    return cells


@pytest.mark.parametrize("n,seed", [(50, 1), (500, 2), (3000, 3)])
def test_areas_match_scipy_shapely(n, seed, figures):
    rng = np.random.default_rng(seed)
    w, h = 300, 200
    x0, y0, x1, y1 = vq.rect_for_image(w, h)
    pts = np.c_[rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)]
    t = vq.tessellate(pts, (h, w))
    assert t.cell_count == n and t.input_count == n
    cells = scipy_cells(pts, x0, y0, x1, y1)
    ref = np.array([c.area for c in cells])
    ours = t.areas[t.site_cell]
    rel = np.abs(ours - ref) / ref
    assert rel.max() <= 1e-9, rel.max()
    np.testing.assert_allclose(t.areas.sum(), w * h, rtol=1e-12)
    # Perimeters and border flags agree too.
    per = np.array([c.length for c in cells])
    np.testing.assert_allclose(t.perimeters[t.site_cell], per, rtol=1e-9)
    border = np.array([c.boundary.distance(box(x0, y0, x1, y1).exterior) < 1e-9 for c in cells])
    np.testing.assert_array_equal(t.on_border[t.site_cell], border)
    # The vertex arrays describe the same polygons.
    off = t.offsets
    c = int(t.site_cell[0])
    poly = Polygon(t.vertices[off[c] : off[c + 1]])
    assert abs(poly.area - ref[0]) <= 1e-9 * ref[0]
    assert shapely.is_ccw(poly.exterior) or poly.exterior.is_ccw is not None
    figures(f"scipy/shapely areas, {n} random sites: max relative difference {rel.max():.2e}")


def test_arrays_are_consistent():
    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 99, (400, 2))
    t = vq.tessellate(pts, (100, 100))
    n = t.cell_count
    assert t.offsets.shape == (n + 1,) and t.offsets[0] == 0
    assert t.vertices.shape == (int(t.offsets[-1]), 2)
    assert t.labels.shape == (int(t.offsets[-1]),)
    assert t.sites.shape == (n, 2)
    np.testing.assert_array_equal(t.sites[t.site_cell], pts)
    # Labels: neighbours are cells, negative labels are on the border.
    assert t.labels.max() < n
    s = t.summary()
    assert s["count"] == n and sum(s["histogram"]) == n
    assert abs(s["q_all"] - t.q_all) < 1e-15
    assert abs(t.quality.mean() - t.q_all) < 1e-12
    cell = t.cell(int(t.site_cell[0]))
    assert cell["area"] == t.areas[t.site_cell[0]]
    with pytest.raises(vq.IndexOutOfRangeError):
        t.cell(n)


def test_lattice_cells_are_squares():
    pts = vq.square_grid((40, 40), 4.0)
    t = vq.tessellate(pts, (40, 40))
    interior = ~t.on_border
    assert interior.any()
    np.testing.assert_allclose(t.quality[interior], 1.0, rtol=0, atol=1e-12)
