"""Guided descriptor matching (globalmatch.images.guided, match_images' descriptor path).

Oracles: OpenCV's brute-force matcher for the nearest descriptors; ground-truth homographies
(Oxford Graffiti), ground-truth disparity (Middlebury Motorcycle, shipped by scikit-image)
and homographies planted by warping an image, for the matches; OpenCV's own ratio test +
RANSAC, rerun here on the same images, as the count to beat.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
skimage_data = pytest.importorskip("skimage.data")
skio = pytest.importorskip("skimage.io")

from globalmatch.cli import main  # noqa: E402
from globalmatch.evaluation import (  # noqa: E402
    label_homography_matches,
    label_stereo_matches,
    summarize,
)
from globalmatch.images.features import to_uint8_gray  # noqa: E402
from globalmatch.images.geometry import estimate_geometry, log10_nfa  # noqa: E402
from globalmatch.images.guided import (  # noqa: E402
    guided_match,
    keypoint_arrays,
    nearest_descriptors,
)
from globalmatch.images.two_view import match_images  # noqa: E402


@pytest.fixture(scope="module")
def motorcycle():
    left, right, disp = skimage_data.stereo_motorcycle()
    return to_uint8_gray(left), to_uint8_gray(right), disp


def _opencv_ratio_ransac(g1, g2, n, model):
    sift = cv2.SIFT_create(nfeatures=n)
    k1, d1 = sift.detectAndCompute(g1, None)
    k2, d2 = sift.detectAndCompute(g2, None)
    p1 = np.array([k.pt for k in k1])
    p2 = np.array([k.pt for k in k2])
    fwd = cv2.BFMatcher(cv2.NORM_L2).knnMatch(d1, d2, k=2)
    rc = np.array([(a.queryIdx, a.trainIdx) for a, b in fwd if a.distance < 0.8 * b.distance])
    if model == "homography":
        _, mask = cv2.findHomography(p1[rc[:, 0]], p2[rc[:, 1]], cv2.RANSAC, 3.0)
    else:
        _, mask = cv2.findFundamentalMat(p1[rc[:, 0]], p2[rc[:, 1]], cv2.FM_RANSAC, 1.0, 0.999)
    keep = mask.ravel().astype(bool)
    return p1, p2, rc[keep, 0], rc[keep, 1]


@pytest.mark.parametrize("binary", [False, True])
def test_nearest_descriptors_agree_with_opencv_bfmatcher(rng, binary):
    if binary:
        a = rng.integers(0, 256, (60, 32), dtype=np.uint8)
        b = rng.integers(0, 256, (80, 32), dtype=np.uint8)
        norm = cv2.NORM_HAMMING
    else:
        a = rng.normal(size=(60, 16)).astype(np.float32)
        b = rng.normal(size=(80, 16)).astype(np.float32)
        norm = cv2.NORM_L2
    idx, dist = nearest_descriptors(a, b, k=3, chunk_size=7)
    ref = cv2.BFMatcher(norm).knnMatch(a, b, k=3)
    ref_dist = np.array([[m.distance for m in ms] for ms in ref])
    np.testing.assert_allclose(dist, ref_dist, rtol=1e-5)
    # Indices agree wherever the distance is not tied (OpenCV's tie order is its own).
    full = np.linalg.norm(a[:, None].astype(float) - b[None].astype(float), axis=2)
    if binary:
        full = np.unpackbits(a[:, None] ^ b[None], axis=2).sum(axis=2).astype(float)
    for i in range(len(a)):
        for t in range(3):
            if np.count_nonzero(np.isclose(full[i], dist[i, t])) == 1:
                assert idx[i, t] == ref[i][t].trainIdx
    np.testing.assert_allclose(np.take_along_axis(full, idx, axis=1), dist, rtol=1e-5)


def test_planted_homography_of_a_smaller_image2(motorcycle):
    """Image 2 is image 1 warped by a known homography into a frame a third of its size."""
    g1 = motorcycle[0]
    h = np.array([[0.45, 0.08, 20.0], [-0.05, 0.5, 15.0], [1.5e-4, 0.0, 1.0]])
    g2 = cv2.warpPerspective(g1, h, (300, 220))
    res = match_images(g1, g2, descriptor="sift", n_points=1500)
    ok = label_homography_matches(res.points1, res.points2, res.row_ind, res.col_ind, h)
    assert res.geometry.model == "homography" and not res.warnings
    assert res.k >= 100 and ok.mean() >= 0.95
    assert res.geometry.inliers.shape == (res.k,)
    # the estimated homography maps the image corners close to the planted one
    corners = np.array([[0, 0, 1], [740, 0, 1], [0, 499, 1], [740, 499, 1.0]])
    a, b = corners @ res.geometry.matrix.T, corners @ h.T
    assert np.max(np.abs(a[:, :2] / a[:, 2:] - b[:, :2] / b[:, 2:])) < 3.0


def test_motorcycle_without_geometry_finds_the_epipolar_geometry(motorcycle):
    g1, g2, disp = motorcycle
    res = match_images(g1, g2, descriptor="sift", n_points=1500)
    assert res.geometry.model == "fundamental" and res.geometry.status == "estimated"
    ok, unknown = label_stereo_matches(
        res.points1, res.points2, res.row_ind, res.col_ind, disp, tol=3.0
    )
    ours = summarize(ok, unknown)
    p1, p2, r, c = _opencv_ratio_ransac(g1, g2, 1500, "fundamental")
    cv_ok, cv_unknown = label_stereo_matches(p1, p2, r, c, disp, tol=3.0)
    theirs = summarize(cv_ok, cv_unknown)
    assert ours["correct"] >= theirs["correct"]
    assert ours["precision"] >= 0.93
    # every round is recorded, the guided ones on the epipolar band
    assert res.rounds[0].support.startswith("2 nearest")
    assert res.rounds[-1].support.startswith("epipolar band")
    assert all(r.n_support > 0 and r.time >= 0 for r in res.rounds)


def test_graffiti_beats_opencv_ratio_ransac(data_dir):
    root = data_dir / "oxford_graffiti"
    g1 = to_uint8_gray(skio.imread(root / "img1.png"))
    g2 = to_uint8_gray(skio.imread(root / "img2.png"))
    h = np.loadtxt(root / "H1to2p")
    res = match_images(g1, g2, descriptor="sift", n_points=2000)
    ok = label_homography_matches(res.points1, res.points2, res.row_ind, res.col_ind, h)
    p1, p2, r, c = _opencv_ratio_ransac(g1, g2, 2000, "homography")
    cv_ok = label_homography_matches(p1, p2, r, c, h)
    assert res.geometry.model == "homography" and res.status == "estimated" and res.success
    assert res.geometry.log10_nfa < -100
    assert ok.sum() >= cv_ok.sum() and ok.mean() >= 0.97


def test_graffiti_wider_baseline_is_still_a_consensus(data_dir):
    """Graffiti 1 -> 3 (a 40 degree viewpoint change): the consensus test keeps the
    homography, and the guided matches still outnumber OpenCV's correct ones."""
    root = data_dir / "oxford_graffiti"
    g1 = to_uint8_gray(skio.imread(root / "img1.png"))
    g3 = to_uint8_gray(skio.imread(root / "img3.png"))
    h = np.loadtxt(root / "H1to3p")
    res = match_images(g1, g3, descriptor="sift", n_points=2000)
    assert res.status == "estimated" and res.geometry.model == "homography"
    assert res.geometry.log10_nfa < -100 and not res.warnings
    ok = label_homography_matches(res.points1, res.points2, res.row_ind, res.col_ind, h)
    p1, p2, r, c = _opencv_ratio_ransac(g1, g3, 2000, "homography")
    assert ok.sum() >= label_homography_matches(p1, p2, r, c, h).sum()


def test_guided_match_on_arrays_is_a_frozen_result(motorcycle):
    g1 = motorcycle[0]
    h = np.array([[0.8, 0.1, 30.0], [-0.1, 0.85, 20.0], [1e-4, 0.0, 1.0]])
    g2 = cv2.warpPerspective(g1, h, (g1.shape[1], g1.shape[0]))
    sift = cv2.SIFT_create(nfeatures=1000)
    k1, d1 = sift.detectAndCompute(g1, None)
    k2, d2 = sift.detectAndCompute(g2, None)
    p1, _, _ = keypoint_arrays(list(k1))
    p2, _, _ = keypoint_arrays(list(k2))
    out = guided_match(p1, p2, d1, d2)
    assert out.pairs.shape == (out.k, 2) and out.k > 100
    assert out.status == "estimated" and out.success and out.geometry.status == "estimated"
    assert out.objective == pytest.approx(out.pair_scores.sum())
    assert label_homography_matches(p1, p2, out.row_ind, out.col_ind, h).mean() >= 0.95
    with pytest.raises(AttributeError):
        out.k_extra = 1  # type: ignore[attr-defined]


def test_given_homography_skips_the_tentative_round(motorcycle):
    g1 = motorcycle[0]
    h = np.array([[1.0, 0.0, -12.0], [0.0, 1.0, 7.0], [0.0, 0.0, 1.0]])
    g2 = cv2.warpPerspective(g1, h, (g1.shape[1], g1.shape[0]))
    res = match_images(g1, g2, descriptor="orb", n_points=800, homography=h)
    assert res.rounds[0].support.startswith("homography transfer")
    # the given model starts the rounds; the final one is re-fitted to the guided matches
    assert res.status == res.geometry.status == "estimated"
    ok = label_homography_matches(res.points1, res.points2, res.row_ind, res.col_ind, h)
    assert res.k >= 100 and ok.mean() >= 0.97


def test_opencv_keypoints_in_and_dmatches_out(motorcycle):
    g1, g2, disp = motorcycle
    sift = cv2.SIFT_create(nfeatures=800)
    k1, d1 = sift.detectAndCompute(g1, None)
    k2, d2 = sift.detectAndCompute(g2, None)
    res = match_images(g1, g2, points1=list(k1), points2=list(k2), descriptors1=d1,
                       descriptors2=d2)  # fmt: skip
    dm = res.to_cv_matches()
    assert len(dm) == res.k > 50
    assert all(isinstance(m, cv2.DMatch) for m in dm)
    # the indices are into the given keypoint lists
    for m in dm[:20]:
        assert k1[m.queryIdx].pt == pytest.approx(tuple(res.points1[m.queryIdx]))
        assert k2[m.trainIdx].pt == pytest.approx(tuple(res.points2[m.trainIdx]))
    canvas = cv2.drawMatches(g1, list(k1), g2, list(k2), dm, None)
    assert canvas.shape[1] == g1.shape[1] + g2.shape[1]
    ok, unknown = label_stereo_matches(res.points1, res.points2, res.row_ind, res.col_ind, disp,
                                       tol=3.0)  # fmt: skip
    assert summarize(ok, unknown)["precision"] >= 0.9
    pts, sizes, _ = keypoint_arrays(list(k1))
    assert sizes.tolist() == [k.size for k in k1] and pts.shape == (len(k1), 2)


def test_no_overlap_returns_no_match_and_says_so(rng, motorcycle):
    from scipy import ndimage

    g1 = motorcycle[0]
    noise = ndimage.gaussian_filter(rng.random((400, 500)), 1.5)
    g2 = ((noise - noise.min()) / np.ptp(noise) * 255).astype(np.uint8)
    res = match_images(g1, g2, descriptor="sift", n_points=1000)
    assert res.k == 0 and res.status == "no_consensus" and not res.success
    assert res.warnings and "overlap" in " ".join(res.warnings)
    assert res.geometry.status == "no_consensus" and res.geometry.log10_nfa >= 0


def test_unrelated_pictures_give_no_consensus_not_wrong_matches():
    """Two different scikit-image pictures: a fundamental matrix fits 14 of 79 tentative
    matches (ratio 0.9) within 2 px, and 14 of 14 guided ones; chance explains it (NFA far
    above 1), so no match is returned and the status says so."""
    a = to_uint8_gray(skimage_data.astronaut())
    b = to_uint8_gray(skimage_data.camera())
    for descriptor in ("sift", "orb"):
        res = match_images(a, b, descriptor=descriptor, n_points=2000)
        assert res.k == 0 and res.pairs.shape == (0, 2)
        assert res.status == "no_consensus" and not res.success
        assert res.geometry.status == "no_consensus" and res.geometry.matrix is None
        assert res.geometry.log10_nfa > 3
        assert "overlap" in " ".join(res.warnings)
        assert res.rounds[0].support.startswith("2 nearest")


def _planted_homography(rng, n_in, n_out):
    h = np.array([[0.9, 0.2, 30.0], [-0.1, 1.1, 10.0], [3e-4, 1e-4, 1.0]])
    x = rng.uniform(0, 640, (n_in, 2))
    q = np.column_stack([x, np.ones(n_in)]) @ h.T
    y = q[:, :2] / q[:, 2:] + rng.normal(0, 0.5, (n_in, 2))
    pts1 = np.vstack([x, rng.uniform(0, 640, (n_out, 2))])
    pts2 = np.vstack([y, rng.uniform(0, 480, (n_out, 2))])
    return h, pts1, pts2, np.column_stack([np.arange(n_in + n_out)] * 2)


@pytest.mark.parametrize("model", ["auto", "homography", "fundamental"])
@pytest.mark.parametrize("n", [12, 50, 500])
def test_consensus_rejects_random_matches(rng, model, n):
    x, y = rng.uniform(0, 640, (n, 2)), rng.uniform(0, 480, (n, 2))
    g = estimate_geometry(x, y, np.column_stack([np.arange(n)] * 2), model=model, min_inliers=0)
    assert g.status == "no_consensus" and not g.found and not g.success
    assert g.log10_nfa >= 0 and "may not overlap" in g.message


def test_consensus_accepts_a_planted_homography_among_outliers(rng):
    h, x, y, pairs = _planted_homography(rng, 25, 75)
    g = estimate_geometry(x, y, pairs, model="homography", min_inliers=0)
    assert g.status == "estimated" and g.success and g.log10_nfa < -20
    assert g.inliers[:25].all() and g.inliers[25:].sum() <= 2
    # The NFA of the true model against an oracle count: 12 true matches among 300 random
    # ones cannot be chance (the 12th residual is ~1 px, a random match lands within 1 px
    # of its transfer with probability ~1e-5), 3 cannot (no more than the sample of 4).
    _, x, y, _ = _planted_homography(np.random.default_rng(1), 12, 300)
    nfa, k = log10_nfa("homography", h, x, y, 2.0, (640.0, 480.0))
    assert nfa < -5 and k >= 12
    _, x, y, _ = _planted_homography(np.random.default_rng(1), 3, 300)
    assert log10_nfa("homography", h, x, y, 2.0, (640.0, 480.0))[0] >= 0


def test_too_few_matches_for_the_geometry_are_reported_not_raised(rng):
    x = rng.uniform(0, 100, (7, 2))
    pairs = np.column_stack([np.arange(7)] * 2)
    g = estimate_geometry(x, x + 1, pairs[:3])
    assert g.status == "too_few_matches" and "4" in g.message and not g.found
    g = estimate_geometry(x, x + 1, pairs, model="fundamental")
    assert g.status == "too_few_matches" and "8" in g.message
    g = estimate_geometry(x, x + 1, pairs[:5], model="homography", min_inliers=12)
    assert g.status == "no_consensus"
    # collinear points: OpenCV cannot fit a homography, the status says so
    line = np.column_stack([np.arange(10.0), np.zeros(10)])
    g = estimate_geometry(line, line, np.column_stack([np.arange(10)] * 2), min_inliers=4)
    assert g.status == "no_consensus" and not g.found and "degenerate" in g.message


def test_guided_errors_name_the_argument(rng, motorcycle):
    g1 = motorcycle[0]
    pts = rng.uniform(20, 200, (10, 2))
    d = rng.normal(size=(10, 8))
    with pytest.raises(ValueError, match="`model`"):
        guided_match(pts, pts, d, d, model="affine")
    with pytest.raises(ValueError, match="one of `homography`"):
        match_images(g1, g1, descriptor="sift", homography=np.eye(3), rectified=True)
    with pytest.raises(ValueError, match="`k` must be 'auto' or a number"):
        match_images(g1, g1, descriptor="sift", n_points=50, k="max")
    with pytest.raises(ValueError, match="`max_distance` applies"):
        match_images(g1, g1, descriptor="sift", max_distance=200.0)
    with pytest.raises(ValueError, match=r"same width|one kind"):
        guided_match(pts, pts, d, d[:, :4])
    with pytest.raises(ValueError, match="one row per point"):
        guided_match(pts, pts, d[:5], d)
    with pytest.raises(TypeError, match=r"mixes cv2\.KeyPoint"):
        keypoint_arrays([cv2.KeyPoint(1.0, 2.0, 3.0), (1.0, 2.0)])
    with pytest.raises(ValueError, match="`homography`"):
        guided_match(pts, pts, d, d, homography=np.eye(2))


def test_cli_guided_match_json(tmp_path, capsys, motorcycle):
    g1 = motorcycle[0]
    h = np.array([[0.9, 0.1, 10.0], [-0.1, 0.9, 30.0], [0.0, 0.0, 1.0]])
    g2 = cv2.warpPerspective(g1, h, (g1.shape[1], g1.shape[0]))
    a, b, out = tmp_path / "a.png", tmp_path / "b.png", tmp_path / "m.csv"
    skio.imsave(a, g1, check_contrast=False)
    skio.imsave(b, g2, check_contrast=False)
    code = main(["match", str(a), str(b), "--descriptor", "sift", "--features", "800",
                 "--out", str(out), "--json"])  # fmt: skip
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["geometry"]["model"] == "homography" and summary["warnings"] == []
    assert len(summary["rounds"]) >= 2
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    proj = np.column_stack([table[:, :2], np.ones(len(table))]) @ h.T
    err = np.linalg.norm(proj[:, :2] / proj[:, 2:] - table[:, 2:4], axis=1)
    assert len(table) == summary["matches"] >= 100 and np.mean(err <= 3) >= 0.97


def test_cli_homography_needs_descriptors(tmp_path, capsys, motorcycle):
    g1 = motorcycle[0][:200, :300]
    a, hfile = tmp_path / "a.png", tmp_path / "H.txt"
    skio.imsave(a, g1, check_contrast=False)
    np.savetxt(hfile, np.eye(3))
    code = main(["match", str(a), str(a), "--homography", str(hfile)])
    err = capsys.readouterr().err
    assert code == 2 and "--homography needs --descriptor" in err
    code = main(["match", str(a), str(a), "--homography", str(hfile), "--rectified"])
    assert code == 2 and "not allowed with argument" in capsys.readouterr().err
