"""Shared pieces of the command line: the parser class, argument types, file readers."""

from __future__ import annotations

import argparse
import sys
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "PROG",
    "Parser",
    "UsageError",
    "fail",
    "k_value",
    "positive_int",
    "read_fundamental",
    "read_image",
    "read_matrix",
]

PROG = "globalmatch"


class UsageError(Exception):
    """A bad command line; reported as one line, exit code 2."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises instead of printing the usage and exiting."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see `{self.prog} --help`)")


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def k_value(text: str) -> int | str:
    if text in ("auto", "knee", "max"):
        return text
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number of matches or one of auto, knee, max, got {text!r}"
        ) from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number of matches >= 0, got {value}")
    return value


def read_image(path: str, what: str) -> NDArray[Any]:
    import os

    if not os.path.isfile(path):
        raise ValueError(f"{what}: no such file: {path}")
    try:
        import imageio.v3 as iio
    except ImportError as exc:
        raise UsageError(
            f"reading images needs the optional image dependencies ({exc}); "
            'install them with: pip install "globalmatch[images]"'
        ) from None
    # Read the bytes ourselves: imageio leaves the file open when it fails to decode it.
    with open(path, "rb") as fh:
        data = fh.read()
    try:
        image = np.asarray(iio.imread(data))
    except Exception as exc:  # imageio raises many types for unreadable files
        raise ValueError(f"{what}: cannot read {path} as an image ({type(exc).__name__})") from None
    if image.ndim == 3 and image.shape[2] not in (3, 4):
        raise ValueError(f"{what}: {path} is not a grayscale or RGB image (shape {image.shape})")
    return image


def read_matrix(path: str, shape: tuple[int, int], what: str) -> NDArray[np.float64]:
    """A finite ``shape`` matrix from a text file; ``what`` names the option in errors."""
    try:
        m = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except OSError:
        raise ValueError(f"{what}: no such file: {path}") from None
    except ValueError as exc:
        raise ValueError(f"{what}: {path} is not a matrix of numbers ({exc})") from None
    if m.size == shape[0] * shape[1]:
        m = m.reshape(shape)
    if m.shape != shape:
        raise ValueError(
            f"{what}: expected a {shape[0]} x {shape[1]} matrix in {path}, got shape {m.shape}"
        )
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{what}: the matrix in {path} has NaN or inf entries")
    return m


def read_fundamental(path: str) -> NDArray[np.float64]:
    return read_matrix(path, (3, 3), "--fundamental")


def fail(message: str) -> int:
    print(f"{PROG}: error: {' '.join(message.split())}", file=sys.stderr)
    return 2
