"""Read QAPLIB instances (``.dat``) and solutions (``.sln``).

QAPLIB (Burkard, Karisch & Rendl, J. Global Optim. 1997) stores a quadratic assignment problem
:math:`\\min_p \\sum_{ij} A_{ij} B_{p(i) p(j)}` as whitespace-separated integers: ``n``, then
the ``n x n`` matrix ``A`` (flows), then ``B`` (distances). Line breaks inside a matrix vary
between files, so the file is read as a token stream. A solution file holds ``n`` and the
optimal cost, then the permutation, 1-based.

Some solution files store the inverse permutation (``kra30a`` and ``tho30`` among the staged
ones): :func:`read_sln` returns the permutation as stored, and :func:`read_instance` checks
both orientations against the stated cost and keeps the one that matches.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from globalmatch import _validation as _v

__all__ = ["QAPInstance", "qap_cost", "read_dat", "read_instance", "read_sln"]


def _tokens(path: Any, name: str) -> list[str]:
    p = _v.as_file_path(path, name)
    with open(p, encoding="ascii") as fh:
        return fh.read().split()


def read_dat(path: str | os.PathLike[str]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The matrices ``(A, B)`` of a QAPLIB ``.dat`` file, as float64 ``(n, n)`` arrays.

    Raises
    ------
    ValueError
        The file does not hold ``1 + 2 n^2`` numbers after its size ``n``.
    """
    tok = _tokens(path, "path")
    try:
        values = np.array([float(t) for t in tok])
    except ValueError as exc:
        raise ValueError(f"`path` {path!s} is not a QAPLIB .dat file: {exc}") from None
    if values.size == 0 or values[0] != int(values[0]) or values[0] < 1:
        raise ValueError(f"`path` {path!s} must start with the size n >= 1")
    n = int(values[0])
    if values.size != 1 + 2 * n * n:
        raise ValueError(
            f"`path` {path!s} must hold n = {n} and then 2 n^2 = {2 * n * n} numbers, got "
            f"{values.size - 1}"
        )
    a = values[1 : 1 + n * n].reshape(n, n)
    b = values[1 + n * n :].reshape(n, n)
    return a, b


def read_sln(path: str | os.PathLike[str]) -> tuple[float, NDArray[np.int64]]:
    """``(cost, permutation)`` of a QAPLIB ``.sln`` file; the permutation 0-based, as stored."""
    tok = _tokens(path, "path")
    try:
        n = int(tok[0])
        cost = float(tok[1])
        perm = np.array([int(t) for t in tok[2:]], dtype=np.int64) - 1
    except (ValueError, IndexError) as exc:
        raise ValueError(f"`path` {path!s} is not a QAPLIB .sln file: {exc}") from None
    if perm.shape != (n,) or not np.array_equal(np.sort(perm), np.arange(n)):
        raise ValueError(f"`path` {path!s} must list a permutation of 1..{n}")
    return cost, perm


def qap_cost(a: NDArray[np.float64], b: NDArray[np.float64], perm: Any) -> float:
    """:math:`\\sum_{ij} A_{ij} B_{p(i) p(j)}` for the 0-based permutation ``perm``."""
    p = np.asarray(perm, dtype=np.int64)
    return float(np.sum(a * b[np.ix_(p, p)]))


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class QAPInstance:
    """A QAPLIB instance with its proven optimum (when a solution file was given).

    Attributes
    ----------
    name : str
    A, B : ndarray of float64, shape (n, n)
    optimum : float or None
        The optimal cost stated in the ``.sln`` file.
    permutation : ndarray of int64, shape (n,), or None
        An optimal permutation ``p`` (0-based, ``i -> p[i]``), oriented so that
        ``qap_cost(A, B, p) == optimum``.
    """

    name: str
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    optimum: float | None
    permutation: NDArray[np.int64] | None

    def __repr__(self) -> str:
        return f"QAPInstance(name={self.name!r}, n={self.n}, optimum={self.optimum!r})"

    @property
    def n(self) -> int:
        """Size of the instance."""
        return int(self.A.shape[0])

    def problem(self) -> Any:
        """The instance as a :class:`~globalmatch.QuadraticProblem` (one full block, every
        row matched; variable ``i * n + k`` means ``p(i) = k``)."""
        from globalmatch.solvers.quadratic_problem import QuadraticProblem

        return QuadraticProblem.from_qap(self.A, self.B)


def read_instance(
    dat: str | os.PathLike[str], sln: str | os.PathLike[str] | None = None
) -> QAPInstance:
    """Read a ``.dat`` file and, optionally, its ``.sln`` file.

    The stored permutation is checked against the stated cost; when only its inverse
    matches (a known inconsistency of some QAPLIB files), the inverse is kept.

    Raises
    ------
    ValueError
        Malformed files, a size mismatch, or a solution whose cost matches neither
        orientation.

    Examples
    --------
    >>> import os, tempfile
    >>> from globalmatch.io import qaplib as io_qaplib
    >>> d = tempfile.mkdtemp()
    >>> _ = open(os.path.join(d, "t.dat"), "w").write("2\\n0 1\\n1 0\\n0 3\\n3 0\\n")
    >>> _ = open(os.path.join(d, "t.sln"), "w").write("2 6\\n2 1\\n")
    >>> inst = io_qaplib.read_instance(os.path.join(d, "t.dat"), os.path.join(d, "t.sln"))
    >>> inst, inst.permutation.tolist()
    (QAPInstance(name='t', n=2, optimum=6.0), [1, 0])
    """
    a, b = read_dat(dat)
    name = os.path.splitext(os.path.basename(os.fspath(dat)))[0]
    if sln is None:
        return QAPInstance(name, a, b, None, None)
    cost, perm = read_sln(sln)
    if perm.shape[0] != a.shape[0]:
        raise ValueError(f"`sln` is for n = {perm.shape[0]} but the instance has n = {a.shape[0]}")
    tol = 1e-9 * max(1.0, abs(cost))
    if abs(qap_cost(a, b, perm) - cost) > tol:
        inverse = np.argsort(perm)
        if abs(qap_cost(a, b, inverse) - cost) > tol:
            raise ValueError(
                f"`sln` states cost {cost} but its permutation gives "
                f"{qap_cost(a, b, perm)} (inverse: {qap_cost(a, b, inverse)})"
            )
        perm = inverse
    return QAPInstance(name, a, b, cost, perm)
