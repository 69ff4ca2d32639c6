"""Text point lists (globalmatch.io.read_points / write_points): round trips and bad files.

Oracles: hand-written text files and the exact arrays written; one test per error message.
"""

from __future__ import annotations

import numpy as np
import pytest

from globalmatch.io import read_points, write_points

# text point lists


def test_points_round_trip_and_formats(tmp_path, rng):
    pts = rng.normal(size=(9, 2))
    write_points(tmp_path / "p.txt", pts)
    assert np.array_equal(read_points(tmp_path / "p.txt", dim=2), pts)
    (tmp_path / "q.txt").write_text("# header\n1, 2\n\n3 4  # comment\n")
    assert read_points(tmp_path / "q.txt").tolist() == [[1, 2], [3, 4]]


@pytest.mark.parametrize(
    ("text", "kwargs", "match"),
    [
        ("1 2\n3 x\n", {}, r"line 2 is not numeric"),
        ("1 2\n3 4 5\n", {}, r"line 2 has 3 coordinates, earlier lines have 2"),
        ("# nothing\n", {}, r"no points found"),
        ("1 2 3\n", {"dim": 2}, r"expected 2 coordinates per point, got 3"),
        ("1 inf\n", {}, r"must be finite"),
    ],
)
def test_points_errors(tmp_path, text, kwargs, match):
    (tmp_path / "e.txt").write_text(text)
    with pytest.raises(ValueError, match=match):
        read_points(tmp_path / "e.txt", **kwargs)


def test_write_points_errors(tmp_path):
    with pytest.raises(ValueError, match=r"`points` must be finite"):
        write_points(tmp_path / "w.txt", [[np.nan, 1.0]])
