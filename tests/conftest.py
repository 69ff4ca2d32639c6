"""Shared fixtures. The oracles themselves live in ``_oracles.py`` beside this file."""

from __future__ import annotations

import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture
def rng(request) -> np.random.Generator:
    """A Generator seeded from the test's node id: deterministic, and different per test."""
    seed = zlib.crc32(request.node.nodeid.encode())
    return np.random.default_rng(seed)
