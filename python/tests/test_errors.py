"""Bad input raises the library's exceptions with its messages."""

import numpy as np
import pytest

import voronoi_quality as vq


def test_hierarchy():
    for name in [
        "NullPointerError", "InvalidArgumentError", "NonFiniteError", "OutsideDomainError",
        "SizeOverflowError", "IndexOutOfRangeError", "BufferTooSmallError", "IoError",
        "DecodeError", "OutOfMemoryError", "InternalError",
    ]:
        assert issubclass(getattr(vq, name), vq.VoronoiQualityError)
    assert issubclass(vq.InvalidArgumentError, ValueError)
    assert issubclass(vq.IoError, OSError)
    assert vq.DecodeError.kind == "decode"


def test_wrong_dtype():
    with pytest.raises(vq.InvalidArgumentError, match="dtype uint8, not float32"):
        vq.good_features_to_track(np.zeros((20, 20), np.float32))
    with pytest.raises(vq.InvalidArgumentError, match="dtype uint8"):
        vq.canny(np.zeros((20, 20), np.uint16))
    with pytest.raises(vq.InvalidArgumentError, match="NumPy uint8 array"):
        vq.canny([[1, 2], [3, 4]])
    with pytest.raises(vq.InvalidArgumentError, match="numbers"):
        vq.tessellate(np.array([["a", "b"]]), (10, 10))
    with pytest.raises(vq.InvalidArgumentError, match="float32"):
        vq.Density.from_array(np.ones((4, 4)))


def test_wrong_ndim():
    with pytest.raises(vq.InvalidArgumentError, match="2 dimensions"):
        vq.canny(np.zeros(100, np.uint8))
    with pytest.raises(vq.InvalidArgumentError, match="2 dimensions"):
        vq.study(np.zeros((4, 4, 3, 2), np.uint8))
    with pytest.raises(vq.InvalidArgumentError, match="channels"):
        vq.canny(np.zeros((10, 10, 2), np.uint8))
    with pytest.raises(vq.InvalidArgumentError, match=r"shape \(N, 2\)"):
        vq.tessellate(np.zeros((5, 3)), (10, 10))
    with pytest.raises(vq.InvalidArgumentError, match=r"shape \(N, 2\)"):
        vq.tessellate(np.zeros(6), (10, 10))


def test_nan_and_outside_sites():
    pts = np.array([[1.0, 2.0], [np.nan, 3.0]])
    with pytest.raises(vq.NonFiniteError, match="site 1 x is NaN"):
        vq.tessellate(pts, (10, 10))
    with pytest.raises(vq.NonFiniteError):
        vq.tessellate(np.array([[1.0, np.inf]]), (10, 10))
    with pytest.raises(vq.OutsideDomainError, match="site 1 .* outside the domain"):
        vq.tessellate(np.array([[1.0, 2.0], [10.0, 3.0]]), (10, 10))
    with pytest.raises(vq.InvalidArgumentError):
        vq.tessellate(np.zeros((0, 2)), (10, 10))
    d = vq.Density.uniform(10, 10)
    with pytest.raises(vq.OutsideDomainError):
        vq.centroid_sites(np.array([[20.0, 2.0]]), d)


def test_zero_size_image():
    for shape in [(0, 10), (10, 0), (0, 0, 3)]:
        with pytest.raises(vq.InvalidArgumentError, match="zero size"):
            vq.good_features_to_track(np.zeros(shape, np.uint8))
    with pytest.raises(vq.InvalidArgumentError):
        vq.Density.uniform(0, 5)


def test_files(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 10)
    with pytest.raises(vq.DecodeError):
        vq.load_image(bad)
    with pytest.raises(vq.IoError, match="cannot open"):
        vq.load_image(tmp_path / "missing.png")
    rows = vq.study_file(bad, generators=["corner"], centroidal=[0])
    assert len(rows) == 1 and rows[0]["error_kind"] == "decode" and rows[0]["error"]


def test_bad_parameters():
    img = np.full((30, 30), 7, np.uint8)
    with pytest.raises(vq.InvalidArgumentError, match="unknown parameter `edge.lowx`"):
        vq.study(img, params={"edge.lowx": 3})
    with pytest.raises(vq.InvalidArgumentError, match="corner.gradient_size: 4 is not allowed"):
        vq.study(img, params={"corner.gradient_size": 4})
    with pytest.raises(vq.InvalidArgumentError, match="unknown generator|not a generator|nope"):
        vq.study(img, generators=["nope"])
    with pytest.raises(vq.InvalidArgumentError):
        vq.good_features_to_track(img, gradient_size=4)
    with pytest.raises(vq.InvalidArgumentError, match="thinning"):
        vq.canny_sites(img, thinning="some")
    with pytest.raises(vq.InvalidArgumentError):
        vq.tessellate(np.zeros((1, 2)), (1, 2, 3, 4, 5))
