"""The stereo demo and its building blocks: features, rectified band support, patch correlation.

Oracles: brute-force dense constructions on small inputs (support, correlation, patches), and the
Middlebury ground-truth disparity for the end-to-end demo.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from globalmatch.demo import label_stereo_matches, load_motorcycle, oblique_view, run_stereo_demo
from globalmatch.images.costs import patch_correlation
from globalmatch.images.features import detect_corners, extract_patches
from globalmatch.images.support import rectified_band

# --------------------------------------------------------------------------------------------
# extract_patches


def _direct_patch(image: np.ndarray, x: float, y: float, size: int) -> np.ndarray:
    h = size // 2
    r, c = round(y), round(x)
    p = image[r - h : r + h + 1, c - h : c + h + 1].astype(float).ravel()
    p = p - p.mean()
    return p / np.linalg.norm(p)


@pytest.mark.parametrize("size", [3, 7, 9])
def test_extract_patches_matches_direct_computation(rng, size):
    image = rng.random((30, 40))
    h = size // 2
    pts = np.column_stack([rng.integers(h, 40 - h, 25), rng.integers(h, 30 - h, 25)]).astype(float)
    pts += rng.uniform(-0.4, 0.4, pts.shape)  # rounds back to the same pixel
    patches, kept = extract_patches(image, pts, size)
    assert kept.dtype == np.int64 and patches.dtype == np.float64
    assert kept.tolist() == list(range(25))
    assert patches.shape == (25, size * size)
    np.testing.assert_allclose(patches.mean(axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(patches, axis=1), 1.0, rtol=1e-12)
    for t, (x, y) in enumerate(pts):
        np.testing.assert_allclose(patches[t], _direct_patch(image, x, y, size), rtol=1e-12)


def test_extract_patches_border_rule(rng):
    image = rng.random((20, 30))  # H = 20 rows, W = 30 columns
    size, h = 7, 3
    pts = np.array(
        [
            [h, h],  # 0: top-left-most allowed centre -> kept
            [h - 1, 10],  # 1: one column too close to the left border -> dropped
            [10, h - 1],  # 2: one row too close to the top -> dropped
            [29 - h, 19 - h],  # 3: bottom-right-most allowed centre -> kept
            [30 - h, 10],  # 4: one column too close to the right -> dropped
            [10, 20 - h],  # 5: one row too close to the bottom -> dropped
            [-50, 10],  # 6: outside the image -> dropped
            [h - 0.4, 10],  # 7: rounds to column h -> kept
            [h - 0.6, 10],  # 8: rounds to column h - 1 -> dropped
            [10, 100],  # 9: outside -> dropped
        ],
        dtype=float,
    )
    patches, kept = extract_patches(image, pts, size)
    assert kept.tolist() == [0, 3, 7]
    assert patches.shape == (3, 49)
    # Row/column order: the patch of the point (x, y) is centred at image[y, x].
    np.testing.assert_allclose(patches[1], _direct_patch(image, 29 - h, 19 - h, size))


def test_extract_patches_drops_flat_patches(rng):
    image = rng.random((20, 20))
    image[:10, :10] = 0.25  # constant block: patches fully inside it are flat
    image[12:, 12:] = 0.0  # zero block: raw patch norm 0 as well
    pts = np.array([[4, 4], [15, 15], [10, 10], [5, 15]], dtype=float)
    patches, kept = extract_patches(image, pts, 5)
    assert kept.tolist() == [2, 3]
    assert np.all(np.isfinite(patches))
    np.testing.assert_allclose(np.linalg.norm(patches, axis=1), 1.0)


def test_extract_patches_empty_and_errors():
    image = np.zeros((10, 10))
    patches, kept = extract_patches(image, np.empty((0, 2)), 5)
    assert patches.shape == (0, 25) and kept.shape == (0,) and kept.dtype == np.int64
    with pytest.raises(ValueError, match="`size` must be odd"):
        extract_patches(image, [[5, 5]], 4)
    with pytest.raises(ValueError, match="`size` must be >= 3"):
        extract_patches(image, [[5, 5]], 1)
    with pytest.raises(ValueError, match="`image` must be 2-D"):
        extract_patches(np.zeros((10, 10, 3)), [[5, 5]], 3)
    with pytest.raises(ValueError, match=r"`points` must have shape \(N, 2\)"):
        extract_patches(image, [1.0, 2.0], 3)
    with pytest.raises(ValueError, match="`points` must be finite"):
        extract_patches(image, [[np.nan, 2.0]], 3)
    with pytest.raises(TypeError, match="`image` must hold real numbers"):
        extract_patches(np.zeros((4, 4), dtype=bool), [[2, 2]], 3)


# --------------------------------------------------------------------------------------------
# detect_corners


def test_detect_corners_xy_order_and_border():
    # A bright rectangle in a wide image: rows 10..29, columns 20..69.
    image = np.zeros((40, 90))
    image[10:30, 20:70] = 1.0
    pts = detect_corners(image, 10, border=3)
    assert pts.dtype == np.float64 and pts.shape == (4, 2)
    # x = column, y = row: every corner is within 2 px of a rectangle corner (x, y).
    expected = np.array([[20, 10], [69, 10], [20, 29], [69, 29]], dtype=float)
    dist = np.abs(pts[:, None, :] - expected[None, :, :]).max(axis=2)
    assert np.all(dist.min(axis=1) <= 2)
    assert np.all(dist.min(axis=0) <= 2)
    # Raster order (row, then column).
    assert np.all(np.diff(pts[:, 1] * 1000 + pts[:, 0]) > 0)
    # A border larger than the distance of the rectangle to the edge removes every corner.
    assert detect_corners(image, 10, border=21).shape == (0, 2)


def test_detect_corners_spacing_border_and_count(rng):
    image = rng.random((120, 160))
    pts = detect_corners(image, 60, min_distance=6, border=10)
    assert 0 < len(pts) <= 60
    assert np.all((pts[:, 0] >= 10) & (pts[:, 0] < 150) & (pts[:, 1] >= 10) & (pts[:, 1] < 110))
    cheb = np.abs(pts[:, None, :] - pts[None, :, :]).max(axis=2)
    np.fill_diagonal(cheb, np.inf)
    assert cheb.min() >= 6
    np.testing.assert_array_equal(pts, detect_corners(image, 60, min_distance=6, border=10))


def test_detect_corners_bucketing_spreads_points():
    # Strong corners on the left half, weak (10x lower contrast) ones on the right half.
    image = np.zeros((64, 128))
    for r in range(8, 56, 12):
        for c in range(8, 120, 12):
            image[r : r + 6, c : c + 6] = 1.0 if c < 64 else 0.1
    # Strongest-first would take every pick from the left half; round-robin over a 1 x 2
    # grid alternates between the halves.
    pts = detect_corners(image, 16, border=4, grid=(1, 2), threshold_rel=0.0)
    assert len(pts) == 16
    assert np.sum(pts[:, 0] < 64) == 8 and np.sum(pts[:, 0] >= 64) == 8
    one_cell = detect_corners(image, 16, border=4, grid=(1, 1), threshold_rel=0.0)
    assert np.all(one_cell[:, 0] < 64)


def test_detect_corners_degenerate_inputs():
    assert detect_corners(np.zeros((50, 50)), 10).shape == (0, 2)
    assert detect_corners(np.eye(50), 0).shape == (0, 2)
    assert detect_corners(np.eye(10), 5, border=5).shape == (0, 2)
    with pytest.raises(ValueError, match="`method`"):
        detect_corners(np.eye(20), 5, method="fast")
    with pytest.raises(ValueError, match="`n_points` must be >= 0"):
        detect_corners(np.eye(20), -1)
    with pytest.raises(ValueError, match="`image` must be 2-D"):
        detect_corners(np.zeros((20, 20, 3)))


# --------------------------------------------------------------------------------------------
# rectified_band


def _band_brute_force(p1, p2, max_dy, dmin, dmax):
    """Dense n1 x n2 construction of the same support (the oracle)."""
    dy = np.abs(p2[None, :, 1] - p1[:, None, 1])
    disp = p1[:, None, 0] - p2[None, :, 0]
    ok = dy <= max_dy
    if dmin is not None:
        ok &= disp >= dmin
    if dmax is not None:
        ok &= disp <= dmax
    return np.nonzero(ok)  # row-major: sorted by row then column


@pytest.mark.parametrize("integer_coords", [False, True])
@pytest.mark.parametrize(
    ("max_dy", "dmin", "dmax"),
    [(1.0, None, None), (1.0, 0.0, 20.0), (0.0, None, 10.0), (2.5, -5.0, None), (3.0, 4.0, 4.0)],
)
@pytest.mark.parametrize("chunk_size", [1, 7, 1 << 20])
def test_rectified_band_matches_brute_force(rng, integer_coords, max_dy, dmin, dmax, chunk_size):
    for n1, n2 in [(0, 5), (5, 0), (1, 1), (30, 40), (60, 25)]:
        if integer_coords:  # many exact ties on the band edges
            p1 = rng.integers(0, 30, (n1, 2)).astype(float)
            p2 = rng.integers(0, 30, (n2, 2)).astype(float)
        else:
            p1 = rng.uniform(0, 30, (n1, 2))
            p2 = rng.uniform(0, 30, (n2, 2))
        supp = rectified_band(
            p1, p2, max_dy=max_dy, min_disparity=dmin, max_disparity=dmax, chunk_size=chunk_size
        )
        rows, cols = supp.rows, supp.cols
        want_r, want_c = _band_brute_force(p1, p2, max_dy, dmin, dmax)
        assert rows.dtype == np.int64 and cols.dtype == np.int64
        np.testing.assert_array_equal(rows, want_r)
        np.testing.assert_array_equal(cols, want_c)


def test_rectified_band_disparity_sign_convention():
    # d = x1 - x2: a right point 5 px to the LEFT of the left point has disparity +5.
    left = np.array([[50.0, 10.0]])
    right = np.array([[45.0, 10.0], [55.0, 10.0]])
    supp = rectified_band(left, right, min_disparity=0.0)
    rows, cols = supp.rows, supp.cols
    assert rows.tolist() == [0] and cols.tolist() == [0]
    supp = rectified_band(left, right, max_disparity=0.0)
    rows, cols = supp.rows, supp.cols
    assert cols.tolist() == [1]


def test_rectified_band_errors():
    p = np.zeros((3, 2))
    with pytest.raises(ValueError, match="`max_dy`"):
        rectified_band(p, p, max_dy=-1.0)
    with pytest.raises(ValueError, match="`min_disparity` must be <= `max_disparity`"):
        rectified_band(p, p, min_disparity=5, max_disparity=1)
    with pytest.raises(ValueError, match="`points2` must have shape"):
        rectified_band(p, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="`points1` must be finite"):
        rectified_band(np.full((1, 2), np.inf), p)
    with pytest.raises(TypeError, match="`max_disparity`"):
        rectified_band(p, p, max_disparity="far")
    with pytest.raises(ValueError, match="`chunk_size`"):
        rectified_band(p, p, chunk_size=0)


# --------------------------------------------------------------------------------------------
# patch_correlation


@pytest.mark.parametrize("chunk_size", [1, 5, 1 << 16])
def test_patch_correlation_matches_dense(rng, chunk_size):
    x = rng.standard_normal((12, 9))
    y = rng.standard_normal((15, 9))
    dense = x @ y.T
    mask = rng.random((12, 15)) < 0.3
    rows, cols = np.nonzero(mask)
    values = patch_correlation(x, y, rows, cols, chunk_size=chunk_size)
    assert values.dtype == np.float64 and values.shape == rows.shape
    np.testing.assert_allclose(values, dense[rows, cols], rtol=1e-12, atol=1e-12)
    # Any order of the pairs, repeated pairs included.
    perm = rng.permutation(np.r_[np.arange(rows.size), np.arange(3)])
    np.testing.assert_allclose(
        patch_correlation(x, y, rows[perm], cols[perm], chunk_size=chunk_size),
        dense[rows[perm], cols[perm]],
        rtol=1e-12,
        atol=1e-12,
    )


def test_patch_correlation_of_normalised_patches_is_ncc(rng):
    image1, image2 = rng.random((20, 20)), rng.random((20, 20))
    pts = np.array([[5.0, 5.0], [10.0, 12.0], [14.0, 6.0]])
    x, _ = extract_patches(image1, pts, 5)
    y, _ = extract_patches(image2, pts, 5)
    rows, cols = np.repeat(np.arange(3), 3), np.tile(np.arange(3), 3)
    values = patch_correlation(x, y, rows, cols)
    for v, i, j in zip(values, rows, cols):
        a = image1[pts[i, 1].astype(int) - 2 :, pts[i, 0].astype(int) - 2 :][:5, :5].ravel()
        b = image2[pts[j, 1].astype(int) - 2 :, pts[j, 0].astype(int) - 2 :][:5, :5].ravel()
        assert v == pytest.approx(np.corrcoef(a, b)[0, 1], abs=1e-12)
    # A patch correlates perfectly with itself.
    np.testing.assert_allclose(patch_correlation(x, x, [0, 1, 2], [0, 1, 2]), 1.0)


def test_patch_correlation_empty_and_errors():
    x, y = np.ones((3, 4)), np.ones((2, 4))
    out = patch_correlation(x, y, np.empty(0, np.int64), np.empty(0, np.int64))
    assert out.shape == (0,) and out.dtype == np.float64
    with pytest.raises(ValueError, match="same number of columns"):
        patch_correlation(x, np.ones((2, 5)), [0], [0])
    with pytest.raises(ValueError, match="`cols` must index the 2 rows of `patches2`"):
        patch_correlation(x, y, [0], [2])
    with pytest.raises(ValueError, match="`rows` must index"):
        patch_correlation(x, y, [-1], [0])
    with pytest.raises(ValueError, match="same length"):
        patch_correlation(x, y, [0, 1], [0])
    with pytest.raises(TypeError, match="`rows` must hold integers"):
        patch_correlation(x, y, [0.5], [0])


# --------------------------------------------------------------------------------------------
# the stereo demo on real data (Middlebury Motorcycle from the scikit-image wheel)

# Measured (optimal / greedy precision at equal count, min_correlation=0.8):
#   n_features=300:  135 matches, 0.940 / 0.940 (greedy has no conflict at this density)
#   n_features=1000: 491 matches, 0.942 / 0.935 (greedy gives 4 right points twice)
_PRECISION_FLOOR = 0.90


@pytest.fixture(scope="module")
def demo_small():
    pytest.importorskip("skimage")

    return run_stereo_demo(plot=None, n_features=300, verbose=False)


@pytest.fixture(scope="module")
def demo_default():
    pytest.importorskip("skimage")

    return run_stereo_demo(plot=None, verbose=False)


@pytest.mark.parametrize("which", ["demo_small", "demo_default"])
def test_demo_precision_and_global_beats_greedy(request, which):
    m = request.getfixturevalue(which)
    opt, gre = m["optimal"], m["greedy"]
    assert m["status"] == "optimal"
    assert opt["matches"] == gre["matches"] > 100
    assert opt["correct"] + opt["wrong"] + opt["unknown"] == opt["matches"]
    assert opt["precision"] >= _PRECISION_FLOOR
    assert opt["precision"] >= gre["precision"]
    assert opt["correct"] >= gre["correct"]
    # Free matching of NCC - t: every matched pair has NCC > t.
    assert opt["total_correlation"] > m["min_correlation"] * opt["matches"]
    assert opt["correct"] <= m["n_matchable"] <= m["n_known"] <= m["n_features"][0]


def test_demo_default_shows_the_global_advantage(demo_default):
    # At the default density greedy takes some right points twice and loses precision.
    assert demo_default["greedy"]["conflicts"] > 0
    assert demo_default["optimal"]["correct"] > demo_default["greedy"]["correct"]


def test_correctness_rule_conventions():
    """The rule (disparity of the LEFT image, x2 = x1 - d, points (x, y)) is the right one:
    the opposite sign or swapped coordinates make nearly every demo match wrong."""
    pytest.importorskip("skimage")
    import globalmatch as gm

    left, right, disp = load_motorcycle()
    c1, c2 = detect_corners(left, 300), detect_corners(right, 300)
    x1, k1 = extract_patches(left, c1, 7)
    x2, k2 = extract_patches(right, c2, 7)
    p1, p2 = c1[k1], c2[k2]
    supp = rectified_band(p1, p2, max_dy=1.0, min_disparity=0.0, max_disparity=64.0)
    rows, cols = supp.rows, supp.cols
    corr = patch_correlation(x1, x2, rows, cols)
    res = gm.solve_assignment(
        gm.SparseCost((len(p1), len(p2)), rows, cols, corr - 0.8),
        maximize=True,
        constraint="free",
    )

    def precision(d, q1=p1, q2=p2):
        ok, unknown = label_stereo_matches(q1, q2, res.row_ind, res.col_ind, d)
        return ok.sum() / (~unknown).sum()

    assert precision(disp) > 0.9
    assert precision(-disp) < 0.05  # x2 = x1 + d
    # Points given as (row, col) instead of (x, y); the disparity grid is transposed to fit.
    assert precision(disp.T, p1[:, ::-1], p2[:, ::-1]) < 0.1


def test_label_stereo_matches_small():
    disp = np.full((5, 10), 2.0)
    disp[0, 0] = np.inf
    p1 = np.array([[5.0, 1.0], [0.0, 0.0], [6.0, 2.0], [7.0, 3.0]])
    p2 = np.array([[3.0, 1.0], [4.0, 3.5], [9.0, 3.0]])
    correct, unknown = label_stereo_matches(p1, p2, [0, 1, 2, 3, 3], [0, 0, 1, 1, 2], disp)
    # 0->0: exact; 1: unknown; 2->1: dy = 1.5 > 1; 3->1: x2 = 4 vs 5, dy = 0.5; 3->2: x2 = 9.
    assert correct.tolist() == [True, False, False, True, False]
    assert unknown.tolist() == [False, True, False, False, False]


def test_demo_writes_picture_and_report(tmp_path, capsys):
    pytest.importorskip("skimage")
    pytest.importorskip("matplotlib")

    path = tmp_path / "demo.png"
    m = run_stereo_demo(plot=path, n_features=150)
    assert m["plot"] == str(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = capsys.readouterr().out
    assert "global optimum" in out and "greedy (local)" in out and "precision" in out
    assert set(m["stage_times"]) >= {"load", "features", "support", "costs", "solve", "plot"}


def test_demo_argument_errors():
    with pytest.raises(ValueError, match="`n_features` must be >= 1"):
        run_stereo_demo(plot=None, n_features=0, verbose=False)
    with pytest.raises(TypeError, match="`n_features` must be an int"):
        run_stereo_demo(plot=None, n_features=10.5, verbose=False)


# --------------------------------------------------------------------------------------------
# the wide-baseline demo: `globalmatch demo` against OpenCV, scored by the known homography

# Measured (astronaut at 50 degrees, 2000 SIFT keypoints): globalmatch 238 correct of 239,
# OpenCV SIFT + ratio 0.8 + RANSAC 113 of 113 (2.1x).
_WIN = 1.5


@pytest.fixture(scope="module")
def demo_cli(tmp_path_factory):
    """``python -m globalmatch demo --json`` in a child process: its stdout and stderr as a
    user's shell would see them (C libraries' prints included)."""
    pytest.importorskip("skimage")
    pytest.importorskip("cv2")
    pytest.importorskip("matplotlib")
    import os
    import pathlib
    import subprocess
    import sys

    import globalmatch

    picture = tmp_path_factory.mktemp("demo") / "demo.png"
    env = dict(os.environ)
    src = str(pathlib.Path(globalmatch.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([src, env.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [sys.executable, "-m", "globalmatch", "demo", "--json", "--plot", str(picture)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
        check=False,
    )
    return proc, picture


def test_demo_json_is_one_object_on_stdout(demo_cli):
    proc, picture = demo_cli
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert out.endswith("\n") and out.count("\n") == 1  # one line: the object, nothing else
    m = json.loads(out)
    assert isinstance(m["globalmatch"]["matches"], int)
    assert isinstance(m["globalmatch"]["correct"], int)
    assert isinstance(m["peer"]["name"], str) and "OpenCV" in m["peer"]["name"]
    assert isinstance(m["peer"]["matches"], int) and isinstance(m["peer"]["correct"], int)
    assert isinstance(m["seconds"], float) and m["seconds"] > 0
    for r in (m["globalmatch"], m["peer"]):
        assert 0 <= r["correct"] <= r["matches"]
        assert r["precision"] == pytest.approx(r["correct"] / r["matches"])
        assert r["time"] > 0
    assert m["image"] == "skimage.data.astronaut" and m["angle"] == 50.0
    assert np.asarray(m["homography"]).shape == (3, 3)
    # progress went to stderr, the picture to its file
    assert "globalmatch demo:" in proc.stderr
    assert m["plot"] == str(picture) and picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_demo_globalmatch_beats_opencv_by_ground_truth(demo_cli):
    m = json.loads(demo_cli[0].stdout)
    gm, cv = m["globalmatch"], m["peer"]
    assert m["same_keypoints"]  # both methods matched the same SIFT keypoints
    assert gm["status"] == "estimated"
    assert cv["correct"] >= 50  # the peer works on this pair; it is beaten, not broken
    assert gm["correct"] >= _WIN * cv["correct"]
    assert gm["precision"] >= 0.95
    assert m["ratio"] == pytest.approx(gm["correct"] / cv["correct"])
    # the homography is the one the docstring describes
    np.testing.assert_allclose(m["homography"], oblique_view((512, 512), 50.0), rtol=1e-12)


def test_oblique_view_is_a_foreshortening_that_fits_the_frame():
    shape = (400, 600)
    h = oblique_view(shape, 50.0, margin=0.05)
    corners = np.array([[0, 0, 1], [600, 0, 1], [600, 400, 1], [0, 400, 1.0]]) @ h.T
    xy = corners[:, :2] / corners[:, 2:]
    # inside the frame, touching both margins along one axis
    assert np.all(xy >= [30 - 1e-9, 20 - 1e-9]) and np.all(xy <= [570 + 1e-9, 380 + 1e-9])
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    assert (np.isclose(lo[0], 30) and np.isclose(hi[0], 570)) or (
        np.isclose(lo[1], 20) and np.isclose(hi[1], 380)
    )
    # the far (left) edge is a fraction of the near one: foreshortening
    left, right = np.linalg.norm(xy[3] - xy[0]), np.linalg.norm(xy[2] - xy[1])
    assert left < 0.3 * right
    # a rotation about the vertical axis keeps the vertical edges vertical
    assert np.isclose(xy[0, 0], xy[3, 0]) and np.isclose(xy[1, 0], xy[2, 0])


def test_demo_cli_table_and_errors(tmp_path, capsys):
    pytest.importorskip("skimage")
    pytest.importorskip("cv2")
    from globalmatch.cli import main
    from globalmatch.demo import run_demo

    assert main(["demo", "--no-plot", "--features", "500"]) == 0
    out = capsys.readouterr().out
    assert "globalmatch (guided global matching)" in out and "OpenCV SIFT" in out
    assert "correct" in out and "x the correct matches" in out
    with pytest.raises(ValueError, match="`image` must name"):
        run_demo(plot=None, image="no_such_picture", verbose=False)
    with pytest.raises(ValueError, match="`angle`"):
        run_demo(plot=None, angle=95.0, verbose=False)
    with pytest.raises(ValueError, match="`n_features` must be >= 1"):
        run_demo(plot=None, n_features=0, verbose=False)
