"""`globalmatch match` and `globalmatch track` on planted image files, and their error lines.

Oracles: image pairs and sequences built by shifting a textured image, so the true displacement
of every feature is known; the written CSV / NPZ / PLY / PNG files are read back independently
(numpy, globalmatch.io's reader is checked elsewhere against hand-written bytes, skimage).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import ndimage

from globalmatch.cli import main

skio = pytest.importorskip("skimage.io")


def _texture(rng, h=100, w=190):
    img = ndimage.gaussian_filter(rng.random((h, w)), 1.0)
    img = (img - img.min()) / (img.max() - img.min())
    return (img * 255).round().astype(np.uint8)


@pytest.fixture
def pair(tmp_path, rng):
    img = _texture(rng)
    left, right = img[:, 10:170], img[:, 16:176]  # x2 = x1 - 6
    a, b = tmp_path / "left.png", tmp_path / "right.png"
    skio.imsave(a, left, check_contrast=False)
    skio.imsave(b, np.stack([right] * 3, axis=2), check_contrast=False)  # colour works too
    return a, b


def test_match_writes_correct_matches_and_pictures(pair, tmp_path, capsys):
    a, b = pair
    out, plot, curve = tmp_path / "m.csv", tmp_path / "m.png", tmp_path / "c.png"
    code = main(
        [
            "match", str(a), str(b), "--rectified", "--band", "0.5", "--min-disparity", "0",
            "--max-disparity", "10", "--features", "150", "--out", str(out), "--plot", str(plot),
            "--curve", str(curve),
        ]
    )  # fmt: skip
    assert code == 0
    text = capsys.readouterr().out
    assert "matches (auto, optimal)" in text
    table = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    assert out.read_text().splitlines()[0] == "x1,y1,x2,y2,score"
    assert len(table) > 30
    np.testing.assert_array_equal(table[:, 0] - table[:, 2], 6)
    np.testing.assert_array_equal(table[:, 1], table[:, 3])
    for png in (plot, curve):
        image = skio.imread(png)
        assert image.ndim == 3 and image.shape[0] > 100


def test_match_json_and_fundamental_file(pair, tmp_path, capsys):
    a, b = pair
    f = tmp_path / "F.txt"
    np.savetxt(f, [[0, 0, 0], [0, 0, -1], [0, 1, 0]])
    assert main(["match", str(a), str(b), "--fundamental", str(f), "--band", "0.5",
                 "--k", "20", "--features", "120", "--json"]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    assert summary["matches"] == 20 and summary["rule"] == "given"
    assert summary["status"] == "optimal" and summary["support"] >= 20


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["match", "{d}/missing.png", "{b}", "--rectified"], "image1: no such file"),
        (["match", "{a}", "{d}/junk.png", "--rectified"], "image2: cannot read"),
        (["match", "{a}", "{b}", "--fundamental", "{d}/missing.txt"], "--fundamental: no such file"),
        (["match", "{a}", "{b}", "--fundamental", "{d}/F2.txt"], "expected a 3 x 3 matrix"),
        (["match", "{a}", "{b}", "--fundamental", "{d}/Fnan.txt"], "NaN or inf"),
        (["match", "{a}", "{b}", "--rectified", "--min-disparity", "155", "--max-disparity", "159"],
         "no candidate pair"),
        (["match", "{a}", "{b}", "--rectified", "--k", "100000"], "at most"),
        (["match", "{a}", "{b}", "--k", "many"], "expected a number of matches"),
        (["match", "{a}", "{b}", "--rectified", "--fundamental", "{d}/F2.txt"], "not allowed with"),
        (["match", "{a}", "{d}/small.png", "--rectified"], "same size"),
        (["track", "{a}", "--out", "{d}/t.npz"], "at least 2 images"),
    ],
)  # fmt: skip
def test_match_and_track_errors_are_one_line(pair, tmp_path, capsys, args, message):
    a, b = pair
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    np.savetxt(tmp_path / "F2.txt", np.eye(2))
    np.savetxt(tmp_path / "Fnan.txt", [[np.nan, 0, 0], [0, 0, -1], [0, 1, 0]])
    skio.imsave(tmp_path / "small.png", np.zeros((20, 20), np.uint8), check_contrast=False)
    argv = [x.format(a=a, b=b, d=tmp_path) for x in args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("globalmatch: error:") and message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_track_reconstructs_a_pan(tmp_path, rng, capsys):
    from globalmatch.io import read_ply

    img = _texture(rng, 110, 220)
    paths = []
    for f in range(5):
        p = tmp_path / f"frame{f}.png"
        skio.imsave(p, img[:, 4 * f : 4 * f + 150], check_contrast=False)
        paths.append(str(p))
    out, ply, plot = tmp_path / "t.npz", tmp_path / "c.ply", tmp_path / "c.png"
    code = main(["track", *paths, "--out", str(out), "--ply", str(ply), "--plot", str(plot),
                 "--max-disparity", "7", "--features", "150", "--no-progress"])  # fmt: skip
    assert code == 0
    text = capsys.readouterr().out
    assert "5 frames" in text and "factorization residual" in text
    data = np.load(out)
    pts = data["points"][:, data["complete"]]  # (F, T, 2)
    assert pts.shape[1] > 20
    np.testing.assert_array_equal(np.diff(pts[..., 0], axis=0), -4.0)
    cloud = read_ply(ply)
    assert cloud.points.shape == (data["inliers"].size, 3)
    assert skio.imread(plot).ndim == 3


def test_match_unrelated_pictures_reports_no_consensus(tmp_path, capsys):
    """Two different pictures with SIFT at 4000 features: chance explains the fundamental
    matrix the tentative matches fit, so no match is written and the status and a warning
    say so (the command still succeeds: no overlap is an outcome, not an error)."""
    pytest.importorskip("cv2")
    from skimage import data

    a, b, out = tmp_path / "a.png", tmp_path / "b.png", tmp_path / "m.csv"
    skio.imsave(a, data.astronaut(), check_contrast=False)
    skio.imsave(b, data.camera(), check_contrast=False)
    code = main(["match", str(a), str(b), "--descriptor", "sift", "--features", "4000",
                 "--out", str(out), "--json"])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0
    summary = json.loads(captured.out)
    assert summary["matches"] == 0 and summary["status"] == "no_consensus"
    geo = summary["geometry"]
    assert geo["status"] == "no_consensus" and geo["matrix"] is None and geo["log10_nfa"] > 0
    assert "may not overlap" in captured.err and summary["warnings"]
    assert out.read_text().strip() == "x1,y1,x2,y2,score"  # the header, no row
    assert set(summary["stage_times"]) >= {"read", "features", "guided", "total"}
