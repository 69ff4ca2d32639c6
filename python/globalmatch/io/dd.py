"""The graph-matching ``.dd`` file format (Torresani et al.'s dual-decomposition code, used by
libmpopt and the gmbench benchmark of Haller et al. 2022): :func:`read_dd`, :func:`write_dd`.

Lines (ids are 0-based integers, costs are minimised, points may stay unmatched)::

    c <comment>
    p <N0> <N1> <A> <E>      # points left / right, number of assignments / edges
    a <id> <i0> <i1> <cost>  # assignment: left point i0 to right point i1
    e <a> <b> <cost>         # pairwise cost paid when assignments a and b are both chosen
    i0 <id> <x> <y>          # optional point coordinates (i1 for the right image)
    n0 <i> <j>               # optional neighbourhood lines (n1 likewise)

The reader keeps the assignments, the edges and the coordinates, and ignores the
neighbourhood lines.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from globalmatch import _validation as _v
from globalmatch.solvers.graph_matching import GraphMatchingProblem
from globalmatch.solvers.support import Support

__all__ = ["DDFile", "read_dd", "write_dd"]


@dataclasses.dataclass(frozen=True, eq=False)
class DDFile:
    """A ``.dd`` file read by :func:`read_dd`.

    Attributes
    ----------
    problem : GraphMatchingProblem
        Its assignments as the support (sorted), unary and pairwise costs.
    ids : ndarray of int64, shape (A,)
        The file's id of each support pair of ``problem`` (``problem.support.rows[v]`` is
        assignment ``ids[v]``).
    points0, points1 : ndarray of float64, shape (N0, 2), (N1, 2)
        Coordinates from the ``i0`` / ``i1`` lines (NaN where absent).
    """

    problem: GraphMatchingProblem
    ids: NDArray[np.int64]
    points0: NDArray[np.float64]
    points1: NDArray[np.float64]


def read_dd(path: str | Path) -> DDFile:
    """Read a ``.dd`` graph-matching file.

    Raises
    ------
    ValueError
        A malformed line (the message gives its number), a missing ``p`` line, an id out of
        range or repeated, or counts that do not match the ``p`` line.
    """
    p = Path(_v.as_file_path(path))
    header: tuple[int, int, int, int] | None = None
    ass: dict[int, tuple[int, int, float]] = {}
    eu: list[int] = []
    ev: list[int] = []
    ec: list[float] = []
    pts: dict[str, dict[int, tuple[float, float]]] = {"i0": {}, "i1": {}}
    with open(p, encoding="utf-8") as fh:
        for n, line in enumerate(fh, 1):
            f = line.split()
            if not f or f[0] == "c" or f[0] in ("n0", "n1"):
                continue
            try:
                if f[0] == "p" and len(f) == 5:
                    if header is not None:
                        raise ValueError("a second `p` line")
                    header = (int(f[1]), int(f[2]), int(f[3]), int(f[4]))
                elif f[0] == "a" and len(f) == 5:
                    a = int(f[1])
                    if a in ass:
                        raise ValueError(f"assignment {a} given twice")
                    ass[a] = (int(f[2]), int(f[3]), float(f[4]))
                elif f[0] == "e" and len(f) == 4:
                    eu.append(int(f[1]))
                    ev.append(int(f[2]))
                    ec.append(float(f[3]))
                elif f[0] in pts and len(f) == 4:
                    pts[f[0]][int(f[1])] = (float(f[2]), float(f[3]))
                else:
                    raise ValueError(f"unknown line {line.strip()!r}")
            except ValueError as exc:
                raise ValueError(f"`path` {p}: line {n}: {exc}") from None
    if header is None:
        raise ValueError(f"`path` {p}: no `p` line")
    n0, n1, na, ne = header
    if len(ass) != na or len(eu) != ne:
        raise ValueError(
            f"`path` {p}: the `p` line announces {na} assignments and {ne} edges, "
            f"the file has {len(ass)} and {len(eu)}"
        )
    ids = np.array(sorted(ass), dtype=np.int64)
    if len(ids) and (ids[0] < 0 or ids[-1] >= na):
        raise ValueError(f"`path` {p}: assignment ids must be 0..{na - 1}")
    r = np.array([ass[int(a)][0] for a in ids], dtype=np.int64)
    c = np.array([ass[int(a)][1] for a in ids], dtype=np.int64)
    u = np.array([ass[int(a)][2] for a in ids], dtype=np.float64)
    if len(r) and (r.min() < 0 or r.max() >= n0 or c.min() < 0 or c.max() >= n1):
        raise ValueError(f"`path` {p}: an assignment's point is out of range for ({n0}, {n1})")
    sup = Support((n0, n1), r, c)
    if len(sup.rows) != len(r):
        raise ValueError(f"`path` {p}: two assignments join the same two points")
    # position of each file id in the sorted support
    order = np.lexsort((c, r))
    pos = np.empty(na, dtype=np.int64)
    pos[ids[order]] = np.arange(na)
    eu_a = np.asarray(eu, dtype=np.int64)
    ev_a = np.asarray(ev, dtype=np.int64)
    if len(eu_a) and (min(eu_a.min(), ev_a.min()) < 0 or max(eu_a.max(), ev_a.max()) >= na):
        raise ValueError(f"`path` {p}: an edge refers to an assignment out of range")
    problem = GraphMatchingProblem(
        sup, u[order], pos[eu_a], pos[ev_a], np.asarray(ec, dtype=np.float64)
    )
    p0 = np.full((n0, 2), np.nan)
    p1 = np.full((n1, 2), np.nan)
    for key, arr in (("i0", p0), ("i1", p1)):
        for i, xy in pts[key].items():
            if 0 <= i < len(arr):
                arr[i] = xy
    return DDFile(problem, ids[order], p0, p1)


def write_dd(
    path: str | Path,
    problem: GraphMatchingProblem,
    *,
    points0: NDArray[np.float64] | None = None,
    points1: NDArray[np.float64] | None = None,
    comment: str | None = None,
) -> None:
    """Write ``problem`` as a ``.dd`` file (assignment ``v`` gets id ``v``; costs in full
    ``repr`` precision, so :func:`read_dd` gives the same problem back)."""
    if not isinstance(problem, GraphMatchingProblem):
        raise TypeError(f"`problem` must be a GraphMatchingProblem, got {type(problem).__name__}")
    p = Path(_v.as_file_path(path))
    s = problem.support
    n0, n1 = s.shape
    lines = []
    if comment:
        lines += [f"c {t}" for t in comment.splitlines()]
    lines.append(f"p {n0} {n1} {len(s.rows)} {len(problem.pair_u)}")
    lines += [
        f"a {v} {i} {j} {float(w)!r}"
        for v, (i, j, w) in enumerate(zip(s.rows.tolist(), s.cols.tolist(), problem.unary.tolist()))
    ]
    lines += [
        f"e {a} {b} {float(w)!r}"
        for a, b, w in zip(
            problem.pair_u.tolist(), problem.pair_v.tolist(), problem.pair_cost.tolist()
        )
    ]
    for key, pts in (("i0", points0), ("i1", points1)):
        if pts is not None:
            arr = _v.as_points(pts, key)
            lines += [f"{key} {i} {x!r} {y!r}" for i, (x, y) in enumerate(arr.tolist())]
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
