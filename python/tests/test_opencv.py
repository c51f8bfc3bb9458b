"""The library against OpenCV (opencv-python-headless) on the same NumPy arrays: corners and
Canny exactly, SIFT keypoints within 0.01 px, on gray, sliced (non-contiguous) and BGR images."""

import cv2
import numpy as np
import pytest

import voronoi_quality as vq

from conftest import IMAGES


def gray(path):
    return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)


def cv_corners(g):
    c = cv2.goodFeaturesToTrack(np.ascontiguousarray(g), 0, 0.01, 1)
    return np.zeros((0, 2)) if c is None else c.reshape(-1, 2).astype(np.float64)


def variants(path):
    """(label, array given to the library, the same image as contiguous gray for OpenCV)."""
    g = gray(path)
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    h, w = g.shape
    sl = g[10 : h - 12, 30 : w - 7]
    yield "gray", g, g
    yield "slice", sl, np.ascontiguousarray(sl)
    yield "column step", g[:, ::2], np.ascontiguousarray(g[:, ::2])
    yield "bgr", bgr, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    yield "bgr slice", bgr[5:-5, 3:-9], cv2.cvtColor(np.ascontiguousarray(bgr[5:-5, 3:-9]), cv2.COLOR_BGR2GRAY)


def test_views_are_read_in_place():
    g = gray(IMAGES[0])
    assert vq._native._reads_in_place(g)
    assert vq._native._reads_in_place(g[10:200, 30:300])
    assert not vq._native._reads_in_place(g[:, ::2])  # a column step is copied (documented)
    bgr = cv2.imread(str(IMAGES[0]))
    assert vq._native._reads_in_place(bgr[10:200, 30:300])


@pytest.mark.parametrize("path", IMAGES, ids=lambda p: p.name)
def test_corners_match_opencv_exactly(path, figures):
    for label, ours_in, cv_in in variants(path):
        ours = vq.good_features_to_track(ours_in)
        theirs = cv_corners(cv_in)
        assert ours.shape == theirs.shape, (label, ours.shape, theirs.shape)
        np.testing.assert_array_equal(ours, theirs, err_msg=label)
    figures(f"corners {path.name}: {len(ours)} corners, identical to cv2.goodFeaturesToTrack on 5 variants")


@pytest.mark.parametrize("path", IMAGES, ids=lambda p: p.name)
def test_canny_matches_opencv_exactly(path):
    for label, ours_in, cv_in in variants(path):
        np.testing.assert_array_equal(vq.canny(ours_in), cv2.Canny(cv_in, 50, 150), err_msg=label)
    g = gray(path)
    np.testing.assert_array_equal(
        vq.canny(g, 30, 90, 5, True), cv2.Canny(g, 30, 90, apertureSize=5, L2gradient=True)
    )


def test_harris_map_matches_opencv():
    g = gray(IMAGES[0])
    ours = vq.corner_harris(g, 2, 3, 0.04)
    theirs = cv2.cornerHarris(g, 2, 3, 0.04)
    np.testing.assert_allclose(ours, theirs, rtol=1e-4, atol=1e-6 * np.abs(theirs).max())


def _match(a, b, tol, size_tol):
    """Fraction of keypoints (x, y, size) of ``a`` with one of ``b`` within ``tol`` px and a
    size within ``size_tol`` (relative)."""
    from scipy.spatial import cKDTree

    if len(a) == 0:
        return 1.0
    if len(b) == 0:
        return 0.0
    tree = cKDTree(b[:, :2])
    hits = 0
    for p in a:
        hits += any(abs(b[j, 2] - p[2]) <= size_tol * p[2] for j in tree.query_ball_point(p[:2], tol))
    return hits / len(a)


def cv_keypoints(g):
    kps = cv2.SIFT_create(0, 3, 0.04, 10, 1.6).detect(np.ascontiguousarray(g), None)
    # One per distinct (pt, size) (OpenCV repeats a keypoint per orientation), in our convention.
    return np.array(sorted({(k.pt[0] - 0.25, k.pt[1] - 0.25, k.size) for k in kps}))


@pytest.mark.parametrize("path", IMAGES, ids=lambda p: p.name)
def test_keypoints_match_opencv(path, figures):
    out = []
    for label, ours_in, cv_in in variants(path):
        if label == "column step":
            continue
        k = vq.detect_keypoints(ours_in)
        assert k.dtype.names == vq.KEYPOINT_DTYPE.names
        ours = np.stack([k["x"], k["y"], k["size"]], axis=1)
        theirs = cv_keypoints(cv_in)
        recall = _match(theirs, ours, 0.01, 0.01)
        precision = _match(ours, theirs, 0.01, 0.01)
        out.append(f"{label} {len(theirs)}/{len(ours)} recall {recall:.4f} precision {precision:.4f}")
        assert recall >= 0.99 and precision >= 0.99, (label, recall, precision)
    figures(f"keypoints {path.name} (OpenCV/ours at 0.01 px, size 1%): " + "; ".join(out))


def test_keypoints_to_cv2_round_trip():
    g = gray(IMAGES[1])
    k = vq.detect_keypoints(g)
    cvk = vq.keypoints_to_cv2(k)
    assert len(cvk) == len(k)
    theirs = np.array([(p.pt[0], p.pt[1], p.size) for p in cv2.SIFT_create().detect(g, None)])
    mine = np.array([(p.pt[0], p.pt[1], p.size) for p in cvk])
    assert _match(mine, theirs, 0.01, 0.01) >= 0.99
    # The octave field packs octave and layer as OpenCV does.
    assert {p.octave & 255 for p in cvk} <= {255, 0, 1, 2, 3, 4, 5, 6, 7, 8}


def test_rgb_flag():
    bgr = cv2.imread(str(IMAGES[0]))
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(vq.to_gray(rgb, rgb=True), cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
    np.testing.assert_array_equal(vq.to_gray(bgr), cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
    bgra = cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA)
    np.testing.assert_array_equal(vq.to_gray(bgra), cv2.cvtColor(bgra, cv2.COLOR_BGRA2GRAY))
    np.testing.assert_array_equal(
        vq.good_features_to_track(rgb, rgb=True), vq.good_features_to_track(bgr)
    )


@pytest.mark.parametrize("quality", [30, 75, 95])
@pytest.mark.parametrize("progressive", [0, 1])
def test_files_decode_as_cv2_imread(tmp_path, quality, progressive):
    """JPEG (libjpeg-turbo's decoder on both sides) and 16-bit PNG (high byte) files written by
    cv2 load to the pixels of cvtColor(imread(path), BGR2GRAY): 0 differing pixels."""
    differing = 0
    for src in IMAGES:
        bgr = cv2.imread(str(src), cv2.IMREAD_COLOR)
        for crop in (bgr, bgr[3:40, 5:42]):
            p = tmp_path / f"{src.stem}_{crop.shape[0]}.jpg"
            assert cv2.imwrite(
                str(p),
                crop,
                [cv2.IMWRITE_JPEG_QUALITY, quality, cv2.IMWRITE_JPEG_PROGRESSIVE, progressive],
            )
            ref = cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2GRAY)
            differing += int(np.count_nonzero(vq.load_image(p) != ref))
            wide = crop.astype(np.uint16) * 256 + np.uint16(quality)
            p16 = tmp_path / f"{src.stem}_{crop.shape[0]}_16.png"
            assert cv2.imwrite(str(p16), wide)
            ref = cv2.cvtColor(cv2.imread(str(p16)), cv2.COLOR_BGR2GRAY)
            differing += int(np.count_nonzero(vq.load_image(p16) != ref))
    print(f"q{quality} progressive={progressive}: {differing} differing pixels")
    assert differing == 0


def test_lenient_and_ignore_orientation_options(tmp_path):
    bgr = cv2.imread(str(IMAGES[0]), cv2.IMREAD_COLOR)
    p = tmp_path / "a.jpg"
    assert cv2.imwrite(str(p), bgr)
    data = p.read_bytes()
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(data[: len(data) * 3 // 4])
    with pytest.raises(vq.DecodeError):
        vq.load_image(cut)
    ref = cv2.cvtColor(cv2.imread(str(cut)), cv2.COLOR_BGR2GRAY)
    assert np.array_equal(vq.load_image(cut, lenient=True), ref)
    # No EXIF here: both settings give the stored image.
    assert np.array_equal(vq.load_image(p, ignore_orientation=True), vq.load_image(p))
