"""CMU Hotel (real data): global landmark matching against greedy, and the factorization residual.

Oracles: the hand-labelled landmarks (row i is the same landmark in every frame, so the truth
is the identity) and the optimality of the global solve (its objective can never be worse than
greedy's on the same scores). The accuracy bars are measured values (benchmarks/bench_hotel.py,
2026-12-13) with a margin. Skipped when the data directory is absent.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from globalmatch.baselines.correlation import greedy_matching
from globalmatch.images.costs import descriptor_distance, patch_correlation
from globalmatch.images.features import extract_patches, to_gray
from globalmatch.images.selection import select_matches
from globalmatch.images.sequence import factorize


def data_root() -> Path:
    env = os.environ.get("GLOBALMATCH_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data"


HOTEL = data_root() / "cmu_hotel"
pytestmark = pytest.mark.skipif(not HOTEL.is_dir(), reason=f"no CMU Hotel data at {HOTEL}")

N = 30
ROWS = np.repeat(np.arange(N, dtype=np.int64), N)
COLS = np.tile(np.arange(N, dtype=np.int64), N)
# (f, f + gap) pairs with gaps 30..50: far enough apart for local matching to fail often
PAIRS = [(0, 30), (10, 50), (20, 70), (30, 90), (40, 80)]


def landmarks(k: int) -> np.ndarray:
    """Frame k's 30 landmarks, 0-based (x, y); file hotel{k+1}.txt holds 1-based ones."""
    return np.loadtxt(HOTEL / "labels" / f"hotel{k + 1}.txt", dtype=np.float64) - 1.0


def shape_context(k: int) -> np.ndarray:
    return np.loadtxt(HOTEL / "shape_context" / f"hotel{k + 1:03d}.scf", dtype=np.float64)


def patches(k: int, size: int = 21) -> np.ndarray:
    from skimage import io

    image = to_gray(io.imread(HOTEL / "images" / f"hotel.seq{k}.png"))
    h = size // 2
    x, kept = extract_patches(np.pad(image, h, mode="reflect"), landmarks(k) + h, size)
    assert kept.tolist() == list(range(N))
    return x


def n_correct(rows: np.ndarray, cols: np.ndarray) -> int:
    return int(np.count_nonzero(rows == cols))


def test_label_files_are_frames_shifted_by_one():
    # hotel{j}.txt belongs to hotel.seq{j-1}.png: 101 of each, 30 landmarks inside 512 x 480
    assert len(list((HOTEL / "labels").glob("hotel*.txt"))) == 101
    assert (HOTEL / "images" / "hotel.seq100.png").is_file()
    p = landmarks(100)
    assert p.shape == (N, 2)
    assert p.min() >= 0 and p[:, 0].max() <= 511 and p[:, 1].max() <= 479


def test_shape_context_global_beats_greedy():
    glob_correct, greedy_correct = [], []
    for f, g in PAIRS:
        d = descriptor_distance(shape_context(f), shape_context(g), ROWS, COLS)
        opt = select_matches(d, ROWS, COLS, (N, N), k=N, maximize=False)
        gr = greedy_matching(d, ROWS, COLS, maximize=False)
        assert opt.k == N and len(gr) == N
        # oracle: the optimum's total distance is never above greedy's
        assert opt.pair_scores.sum() <= gr.pair_scores.sum() + 1e-9
        glob_correct.append(n_correct(opt.row_ind, opt.col_ind))
        greedy_correct.append(n_correct(gr.row_ind, gr.col_ind))
    # measured: global [26, 24, 20, 20, 30] = 120, greedy [23, 10, 18, 18, 28] = 97 of 150
    assert all(a >= b for a, b in zip(glob_correct, greedy_correct)), (
        glob_correct,
        greedy_correct,
    )
    assert sum(glob_correct) >= 110
    assert sum(glob_correct) >= sum(greedy_correct) + 15


def test_patch_correlation_global_at_least_greedy():
    glob_correct, greedy_correct = 0, 0
    for f, g in PAIRS:
        s = patch_correlation(patches(f), patches(g), ROWS, COLS)
        opt = select_matches(s, ROWS, COLS, (N, N), k=N)
        gr = greedy_matching(s, ROWS, COLS)
        assert opt.pair_scores.sum() >= gr.pair_scores.sum() - 1e-9
        glob_correct += n_correct(opt.row_ind, opt.col_ind)
        greedy_correct += n_correct(gr.row_ind, gr.col_ind)
    # measured: global 82, greedy 78 of 150 (21 x 21 patches)
    assert glob_correct >= greedy_correct
    assert glob_correct >= 70


@pytest.mark.parametrize(
    ("frames", "bar"),
    [
        (list(range(6)), 1.0),  # measured 0.846 px
        (list(range(0, 60, 10)), 1.5),  # measured 1.298 px
    ],
)
def test_landmark_factorization_residual(frames, bar):
    pts = [landmarks(k) for k in frames]
    W = np.vstack([np.stack([p[:, 0] for p in pts]), np.stack([p[:, 1] for p in pts])])
    fac = factorize(W)
    assert fac.shape.shape == (N, 3)
    assert fac.residual_rms < bar
    # integer-pixel labels leave a residual (rounding alone is 0.29 px RMS before the fit)
    assert fac.residual_rms > 0.2
