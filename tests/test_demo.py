"""The demos (globalmatch.demo): the wide-baseline demo (``globalmatch demo``) and the
Motorcycle stereo demo (``globalmatch demo --stereo``, ``run_stereo_demo``) with its
correctness rule.

Oracles: the known homography of the wide-baseline pair, against OpenCV SIFT + ratio test +
RANSAC on the same keypoints; the Middlebury ground-truth disparity for the stereo demo.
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
