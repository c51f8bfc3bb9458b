"""Arrays returned by a tessellation borrow its buffers and keep it alive."""

import gc
import sys
import weakref

import numpy as np
import pytest

import voronoi_quality as vq


def test_arrays_outlive_the_tessellation():
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 499, (20000, 2))
    t = vq.tessellate(pts, (500, 500))
    expected = {k: np.array(getattr(t, k)) for k in ["areas", "quality", "vertices", "offsets", "labels", "site_cell", "on_border", "perimeters", "sites"]}
    views = {k: getattr(t, k) for k in expected}
    # No copy: the arrays are views of the tessellation's buffers, whose base is the object.
    for k, v in views.items():
        assert v.base is t, k
        assert not v.flags.writeable, k
        assert not v.flags.owndata, k
    before = sys.getrefcount(t)
    a2 = t.areas
    assert sys.getrefcount(t) == before + 1
    del a2
    assert sys.getrefcount(t) == before
    ref = weakref.ref(t) if hasattr(t, "__weakref__") else None
    del t
    gc.collect()
    # Allocate and free plenty to reuse freed memory, then read the arrays again.
    for _ in range(5):
        junk = [vq.tessellate(rng.uniform(0, 99, (5000, 2)), (100, 100)) for _ in range(3)]
        del junk
        gc.collect()
    for k, v in views.items():
        np.testing.assert_array_equal(v, expected[k], err_msg=k)
    assert views["areas"].sum() == pytest.approx(500 * 500, rel=1e-12)
    if ref is not None:
        assert ref() is not None
    views.clear()
    gc.collect()


def test_arrays_are_read_only():
    t = vq.tessellate(np.array([[1.0, 1.0], [3.0, 2.0]]), (5, 5))
    a = t.areas
    with pytest.raises(ValueError):
        a[0] = 1.0


def test_inputs_are_not_modified_and_not_held():
    pts = np.random.default_rng(1).uniform(0, 9, (50, 2))
    copy = pts.copy()
    rc = sys.getrefcount(pts)
    t = vq.tessellate(pts, (10, 10))
    assert sys.getrefcount(pts) == rc
    np.testing.assert_array_equal(pts, copy)
    pts[:] = 0  # the tessellation keeps its own copy of the sites
    assert t.sites.min() > -0.5 and (t.sites != 0).any()
    # The input is writable again after the call (the read-only borrow was released).
    pts[0, 0] = 1.0
