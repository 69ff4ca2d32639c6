"""examples/tracking.py: gated frame-to-frame tracking through globalmatch.compat.lapjv."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "tracking.py"


@pytest.fixture(scope="module")
def tracking():
    spec = importlib.util.spec_from_file_location("_example_tracking", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        del sys.modules[spec.name]


def test_tracking_example_recovers_identities(tracking, tmp_path, capsys):
    plot = tmp_path / "tracks.png"
    accuracy = tracking.main(["--frames", "60", "--objects", "15", "--plot", str(plot)])
    assert accuracy >= 0.95
    assert "ID accuracy:" in capsys.readouterr().out
    assert plot.stat().st_size > 10_000


def test_tracking_ids_follow_ground_truth(tracking):
    frames = tracking.make_sequence(20, 80, seed=5)
    ids = tracking.track(frames)
    assert tracking.id_accuracy(frames, ids) >= 0.95
    # A perfect tracker scores 1; one new id per detection scores about 1 / track length.
    perfect = [np.where(f.gt_ids >= 0, f.gt_ids, 10_000 + t) for t, f in enumerate(frames)]
    assert tracking.id_accuracy(frames, perfect) == 1.0
    fresh, start = [], 0
    for f in frames:
        fresh.append(np.arange(start, start + len(f.gt_ids)))
        start += len(f.gt_ids)
    assert tracking.id_accuracy(frames, fresh) < 0.05


def test_tracking_with_lap_gives_the_same_tracks(tracking):
    lap = pytest.importorskip("lap")
    frames = tracking.make_sequence(25, 60, seed=2)
    ours = tracking.track(frames)
    theirs = tracking.track(frames, solver=lap.lapjv)
    assert all(np.array_equal(a, b) for a, b in zip(ours, theirs))
