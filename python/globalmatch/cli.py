"""The ``globalmatch`` command line: argument parsing and file I/O only.

Subcommands:

``globalmatch solve problem.npz [--k N] [--constraint k|rows|free] [--maximize] --out matches.csv [--json]``
    Solve a linear assignment problem stored in an ``.npz`` archive holding either a dense
    ``cost`` (and optionally a boolean ``support`` of the same shape), or a sparse cost as
    ``shape`` (2 ints), ``rows``, ``cols`` and ``values``. Writes the matched pairs to a CSV file
    with header ``row,col,cost`` and prints a summary (JSON with ``--json``).

``globalmatch match left.png right.png [--fundamental F.txt | --rectified] [--band PX] [--max-disparity D] [--k N|auto|knee|max] [--out matches.csv] [--plot matches.png]``
    Globally optimal correlation matches between two images (:func:`globalmatch.matching.match_images`).
    Writes ``x1,y1,x2,y2,score`` rows, a picture of the matches and, with ``--curve``, of the
    optimal value curve.

``globalmatch track frame*.png --out tracks.npz [--ply cloud.ply] [--plot cloud.png]``
    Match consecutive frames, chain the matches into tracks, drop tracks far from the rank-3
    subspace and reconstruct them by Tomasi-Kanade factorization (orthographic).

``globalmatch trinocular a.png b.png c.png --cameras P1.txt P2.txt P3.txt [--points ...] [--out triplets.csv] [--plot triplets.png]``
    Calibrated trinocular matching, solved to proven optimality
    (:func:`globalmatch.trinocular.match_trinocular`; see ``globalmatch._cli_trinocular``).

``globalmatch demo [--plot PATH] [--features N]``
    Match features between the two views of scikit-image's Motorcycle stereo pair (needs the
    ``images`` extra) and save a figure.

Bad files or arguments print one line ``globalmatch: error: ...`` on stderr and exit with code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import zipfile
from collections.abc import Sequence
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

import globalmatch
from globalmatch.errors import InfeasibleError
from globalmatch.solvers import AssignmentResult, SparseCost, solve_assignment

__all__ = ["main"]

_PROG = "globalmatch"
_SPARSE_KEYS = ("shape", "rows", "cols", "values")


class _UsageError(Exception):
    """A bad command line; reported as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises instead of printing the usage and exiting."""

    def error(self, message: str) -> NoReturn:
        raise _UsageError(f"{message} (see `{self.prog} --help`)")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _k_value(text: str) -> int | str:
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


def _build_parser() -> _Parser:
    parser = _Parser(
        prog=_PROG,
        description="Globally optimal sparse correspondences.",
    )
    parser.add_argument(
        "--version", action="version", version=f"%(prog)s {globalmatch.__version__}"
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    solve = commands.add_parser(
        "solve",
        help="solve a linear assignment problem stored in an .npz file",
        description=(
            "Solve min (or max) sum c_ij P_ij over partial permutations P on the support. "
            "The .npz holds either a dense `cost` (and optionally a boolean `support`), or "
            "`shape`, `rows`, `cols`, `values`."
        ),
    )
    solve.add_argument("problem", help="the problem, an .npz archive")
    solve.add_argument(
        "--k",
        type=int,
        default=None,
        help="number of pairs (constraint k; default: as many as the support admits)",
    )
    solve.add_argument(
        "--constraint",
        choices=("k", "rows", "free"),
        default="k",
        help="k: exactly k pairs; rows: every row matched; free: any number (default: k)",
    )
    solve.add_argument("--maximize", action="store_true", help="maximise the total instead")
    solve.add_argument(
        "--out", required=True, metavar="CSV", help="where to write the pairs (row,col,cost)"
    )
    solve.add_argument("--json", action="store_true", help="print a JSON summary to stdout")
    solve.set_defaults(func=_cmd_solve)

    match = commands.add_parser(
        "match",
        help="globally optimal correlation matches between two images",
        description=(
            "Detect features in both images, restrict the candidate pairs to an epipolar band "
            "(--fundamental), a rectified band (--rectified) or a displacement bound "
            "(--max-disparity), score them by patch correlation and take the globally optimal "
            "one-to-one matching. --k auto keeps pairs whose marginal correlation exceeds "
            "--min-correlation."
        ),
    )
    match.add_argument("image1", help="first (left) image file")
    match.add_argument("image2", help="second (right) image file")
    where = match.add_mutually_exclusive_group()
    where.add_argument(
        "--fundamental",
        metavar="F.txt",
        help="3 x 3 fundamental matrix (text, x2^T F x1 = 0): match inside the epipolar band",
    )
    where.add_argument(
        "--rectified", action="store_true", help="the pair is rectified: match along rows"
    )
    match.add_argument(
        "--band",
        type=float,
        default=2.0,
        metavar="PX",
        help="epipolar band half-width in px (default: 2)",
    )
    match.add_argument(
        "--min-disparity",
        type=float,
        default=None,
        metavar="D",
        help="smallest x1 - x2 (with --rectified)",
    )
    match.add_argument(
        "--max-disparity",
        type=float,
        default=None,
        metavar="D",
        help="largest x1 - x2 with --rectified, else largest displacement |x2 - x1| in px",
    )
    match.add_argument(
        "--k",
        type=_k_value,
        default="auto",
        metavar="N|auto|knee|max",
        help="number of matches, or the rule that picks it (default: auto)",
    )
    match.add_argument(
        "--min-correlation",
        type=float,
        default=0.8,
        metavar="T",
        help="with --k auto: smallest marginal correlation of a match (default: 0.8)",
    )
    match.add_argument(
        "--features", type=_positive_int, default=2000, metavar="N", help="per image (2000)"
    )
    match.add_argument(
        "--detector", choices=("shi_tomasi", "harris", "canny"), default="shi_tomasi"
    )
    match.add_argument(
        "--min-distance",
        type=_positive_int,
        default=5,
        metavar="PX",
        help="smallest distance between two features (default: 5)",
    )
    match.add_argument("--patch", type=_positive_int, default=7, metavar="N", help="patch side")
    match.add_argument(
        "--descriptor",
        choices=("patch", "sift", "orb"),
        default="patch",
        help="compare patches by correlation (default) or OpenCV descriptors by distance",
    )
    match.add_argument(
        "--max-distance",
        type=float,
        default=None,
        metavar="D",
        help="with --k auto and SIFT/ORB: largest distance of a marginal match (250 / 64)",
    )
    match.add_argument("--out", metavar="CSV", help="write the matches (x1,y1,x2,y2,score)")
    match.add_argument("--plot", metavar="PNG", help="draw the matches over the two images")
    match.add_argument("--curve", metavar="PNG", help="draw the optimal value curve")
    match.add_argument("--json", action="store_true", help="print a JSON summary to stdout")
    match.set_defaults(func=_cmd_match)

    track = commands.add_parser(
        "track",
        help="match a sequence, chain tracks, reconstruct by factorization",
        description=(
            "Match every frame to the next (displacements up to --max-disparity px), chain the "
            "matches into tracks, keep the tracks seen in every frame, drop those far from the "
            "rank-3 subspace of the track matrix, and reconstruct them by Tomasi-Kanade "
            "factorization (orthographic, metric upgrade)."
        ),
    )
    track.add_argument("frames", nargs="+", help="the frames, in order (at least 3 for 3-D)")
    track.add_argument("--out", required=True, metavar="NPZ", help="write the tracks")
    track.add_argument("--ply", metavar="PLY", help="write the reconstructed points")
    track.add_argument("--plot", metavar="PNG", help="draw the reconstructed points")
    track.add_argument(
        "--max-disparity", type=float, default=30.0, metavar="D", help="px per frame (30)"
    )
    track.add_argument("--k", type=_k_value, default="auto", metavar="N|auto|knee|max")
    track.add_argument("--min-correlation", type=float, default=0.8, metavar="T")
    track.add_argument(
        "--features", type=_positive_int, default=500, metavar="N", help="per frame (500)"
    )
    track.add_argument("--patch", type=_positive_int, default=7, metavar="N", help="patch side")
    track.add_argument(
        "--max-residual",
        type=float,
        default=None,
        metavar="PX",
        help="drop tracks farther than this from the rank-3 fit (default: a robust rule)",
    )
    track.add_argument("--no-progress", action="store_true", help="no progress bar")
    track.set_defaults(func=_cmd_track)

    demo = commands.add_parser(
        "demo",
        help="match features on scikit-image's Motorcycle stereo pair (needs the images extra)",
        description=(
            "Match corner features between the two views of the Middlebury Motorcycle pair "
            "shipped with scikit-image, score them against the ground-truth disparity and save "
            "a figure."
        ),
    )
    demo.add_argument(
        "--plot",
        default="globalmatch_demo.png",
        metavar="PATH",
        help="where to save the figure (default: globalmatch_demo.png)",
    )
    demo.add_argument(
        "--features",
        type=_positive_int,
        default=None,
        metavar="N",
        help="corners detected per image (default: the demo's own, see globalmatch.demo.run_demo)",
    )
    demo.set_defaults(func=_cmd_demo)
    from globalmatch._cli_register import add_parsers as _add_register_parsers

    _add_register_parsers(commands)  # register, register2d (issue 5)
    from globalmatch._cli_trinocular import add_parsers as _add_trinocular_parsers

    _add_trinocular_parsers(commands)  # trinocular (issue 4)
    return parser


# --------------------------------------------------------------------------------------------
# solve


def _load_problem(path: str) -> tuple[NDArray[Any] | SparseCost, NDArray[Any] | None]:
    """Read ``(cost, support)`` from an .npz archive; cost is dense or a SparseCost."""
    if not zipfile.is_zipfile(path):  # OSError if it cannot be read at all
        with open(path, "rb") as handle:
            is_npy = handle.read(6) == b"\x93NUMPY"
        kind = "a single .npy array" if is_npy else "a file that is not a zip archive"
        raise ValueError(f"{path}: expected an .npz archive, got {kind}")
    try:
        archive = np.load(path, allow_pickle=False)
    except (ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: not a readable .npz archive ({exc})") from None
    with archive:
        keys = set(archive.files)
        sparse_keys = keys.intersection(_SPARSE_KEYS)
        wanted = "either `cost` (and optionally `support`) or `shape`, `rows`, `cols`, `values`"
        found = ", ".join(f"`{key}`" for key in sorted(keys)) or "none"
        try:
            if "cost" in keys and not sparse_keys:
                support = archive["support"] if "support" in keys else None
                return archive["cost"], support
            if "cost" not in keys and "support" not in keys and len(sparse_keys) == 4:
                return (
                    SparseCost(
                        tuple(archive["shape"].tolist()),
                        archive["rows"],
                        archive["cols"],
                        archive["values"],
                    ),
                    None,
                )
        except ValueError as exc:
            # np.load refuses object arrays without pickling; say which file.
            raise ValueError(f"{path}: {exc}") from None
        raise ValueError(f"{path}: expected {wanted}; found {found}")


def _pair_costs(cost: NDArray[Any] | SparseCost, result: AssignmentResult) -> NDArray[np.float64]:
    """The cost value of each matched pair, in the order of ``result.row_ind``."""
    if not isinstance(cost, SparseCost):
        dense = np.asarray(cost, dtype=np.float64)
        return dense[result.row_ind, result.col_ind]
    # Column matched to each row (-1 if none); the support entries of matched pairs are the
    # ones whose column agrees. Duplicates were rejected by the solver, so each occurs once.
    match = np.full(cost.shape[0], -1, dtype=np.int64)
    match[result.row_ind] = result.col_ind
    hit = np.flatnonzero(match[cost.rows] == cost.cols)
    by_row = np.empty(cost.shape[0], dtype=np.float64)
    by_row[cost.rows[hit]] = cost.values[hit]
    return by_row[result.row_ind]


def _write_csv(path: str, result: AssignmentResult, pair_costs: NDArray[np.float64]) -> None:
    with open(path, "w", encoding="utf-8", newline="\n") as out:
        out.write("row,col,cost\n")
        for row, col, value in zip(
            result.row_ind.tolist(), result.col_ind.tolist(), pair_costs.tolist()
        ):
            out.write(f"{row},{col},{value!r}\n")


def _cmd_solve(args: argparse.Namespace) -> int:
    cost, support = _load_problem(args.problem)
    start = time.perf_counter()
    result = solve_assignment(
        cost, support=support, k=args.k, constraint=args.constraint, maximize=args.maximize
    )
    elapsed = time.perf_counter() - start
    _write_csv(args.out, result, _pair_costs(cost, result))
    shape = [int(result.row_dual.shape[0]), int(result.col_dual.shape[0])]
    if args.json:
        summary = {
            "k": result.k,
            "cost": result.cost,
            "status": result.status,
            "success": result.success,
            "nit": result.nit,
            "k_dual": result.k_dual,
            "dual_objective": result.dual_objective,
            "time": elapsed,
            "shape": shape,
            "constraint": result.constraint,
            "maximize": result.maximize,
            "out": args.out,
        }
        print(json.dumps(summary))
    else:
        goal = "maximum" if result.maximize else "minimum"
        print(
            f"{result.status}: {result.k} pairs, {goal} cost {result.cost:.10g} "
            f"(constraint {result.constraint!r}, {shape[0]} x {shape[1]}, "
            f"{result.nit} searches, {elapsed * 1e3:.3g} ms)"
        )
        print(f"wrote {args.out}")
    return 0


# --------------------------------------------------------------------------------------------
# match and track


def _read_image(path: str, what: str) -> NDArray[Any]:
    import os

    if not os.path.isfile(path):
        raise ValueError(f"{what}: no such file: {path}")
    try:
        import imageio.v3 as iio
    except ImportError as exc:
        raise _UsageError(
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


def _read_matrix(path: str, shape: tuple[int, int], what: str) -> NDArray[np.float64]:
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


def _read_fundamental(path: str) -> NDArray[np.float64]:
    return _read_matrix(path, (3, 3), "--fundamental")


def _cmd_match(args: argparse.Namespace) -> int:
    from globalmatch.matching import match_images

    tic = time.perf_counter()
    image1 = _read_image(args.image1, "image1")
    image2 = _read_image(args.image2, "image2")
    fundamental = None if args.fundamental is None else _read_fundamental(args.fundamental)
    read = time.perf_counter() - tic
    res = match_images(
        image1,
        image2,
        fundamental=fundamental,
        rectified=args.rectified,
        band=args.band,
        min_disparity=args.min_disparity,
        max_disparity=args.max_disparity,
        k=args.k,
        min_correlation=args.min_correlation,
        n_points=args.features,
        detector=args.detector,
        min_distance=args.min_distance,
        patch_size=args.patch,
        descriptor=args.descriptor,
        max_distance=args.max_distance,
        curve=False,  # not printed; --curve plots the full curve (its own solve)
    )
    if args.out:
        table = np.column_stack([res.matches, res.scores])
        np.savetxt(
            args.out, table, delimiter=",", header="x1,y1,x2,y2,score", comments="", fmt="%.6g"
        )
    if args.plot:
        from globalmatch.plotting import plot_matches

        plot_matches(
            image1,
            image2,
            res.points1,
            res.points2,
            [(f"{res.k} matches ({res.rule})", res.rows, res.cols, None, None)],
            path=args.plot,
        )
    if args.curve:
        from globalmatch.plotting import plot_curve

        plot_curve(
            res.full_curve(),
            k=res.k,
            threshold=args.min_correlation if res.rule == "auto" and res.maximize else None,
            ylabel="optimal total correlation" if res.maximize else "optimal total distance",
            path=args.curve,
        )
    total = time.perf_counter() - tic
    summary = {
        "features": [len(res.points1), len(res.points2)],
        "support": res.n_support,
        "matches": res.k,
        "rule": res.rule,
        "status": res.status,
        "mean_score": float(res.scores.mean()) if res.k else None,
        "times": {"read": read, **res.times, "total": total},
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        t = res.times
        print(
            f"{res.k} matches ({res.rule}, {res.status}) from {len(res.points1)} x "
            f"{len(res.points2)} features, {res.n_support} candidate pairs; "
            f"features {t['features']:.3f} s, support {t['support']:.3f} s, "
            f"costs {t['costs']:.3f} s, solve {t['solve']:.3f} s, total {total:.3f} s"
        )
        for what, path in (("matches", args.out), ("picture", args.plot), ("curve", args.curve)):
            if path:
                print(f"  {what}: {path}")
    return 0


def _cmd_track(args: argparse.Namespace) -> int:
    from globalmatch.io import write_ply
    from globalmatch.matching import match_sequence
    from globalmatch.sequence import factorize, reject_outlier_tracks, track_matrix

    frames = [_read_image(path, f"frames[{f}]") for f, path in enumerate(args.frames)]
    seq = match_sequence(
        frames,
        max_disparity=args.max_disparity,
        k=args.k,
        min_correlation=args.min_correlation,
        n_points=args.features,
        patch_size=args.patch,
        progress=not args.no_progress,
    )
    complete = seq.tracks.complete()
    w = track_matrix(complete, seq.points)
    out: dict[str, Any] = {
        "index": seq.tracks.index,
        "points": seq.tracks.points(seq.points),
        "complete": np.flatnonzero(seq.tracks.is_complete),
    }
    message = (
        f"{len(frames)} frames, {seq.tracks.n_tracks} tracks, {complete.n_tracks} seen in "
        "every frame"
    )
    if len(frames) >= 3 and complete.n_tracks >= 4:
        keep, residuals = reject_outlier_tracks(w, threshold=args.max_residual)
        fac = factorize(w[:, keep])
        out.update(
            inliers=out["complete"][keep],
            shape=fac.shape,
            motion=fac.motion,
            residuals=residuals,
        )
        message += (
            f"; {int(keep.sum())} kept by the rank-3 test; factorization residual "
            f"{fac.residual_rms:.3f} px RMS"
        )
        if not fac.metric_ok:
            message += (
                " (the metric upgrade failed, likely too little rotation over these frames: "
                "the shape is affine, not Euclidean)"
            )
        if args.ply:
            write_ply(args.ply, fac.shape)
            message += f"; points: {args.ply}"
        if args.plot:
            from globalmatch.plotting import plot_point_cloud

            plot_point_cloud(fac.shape, path=args.plot, title="Tomasi-Kanade factorization")
            message += f"; picture: {args.plot}"
    elif args.ply or args.plot:
        raise ValueError(
            "3-D reconstruction needs at least 3 frames and 4 complete tracks, got "
            f"{len(frames)} frames and {complete.n_tracks} complete tracks"
        )
    np.savez_compressed(args.out, **out)
    print(message + f"; tracks: {args.out}")
    return 0


# --------------------------------------------------------------------------------------------
# demo


def _cmd_demo(args: argparse.Namespace) -> int:
    try:
        from globalmatch.demo import run_demo
    except ImportError as exc:
        raise _UsageError(
            f"the demo needs the optional image dependencies ({exc}); "
            'install them with: pip install "globalmatch[images]"'
        ) from None
    options = {} if args.features is None else {"n_features": args.features}
    run_demo(plot=args.plot, **options)
    return 0


# --------------------------------------------------------------------------------------------
# entry point


def _fail(message: str) -> int:
    print(f"{_PROG}: error: {' '.join(message.split())}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        return _fail(str(exc))
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else 0
    try:
        return int(args.func(args))
    except _UsageError as exc:
        return _fail(str(exc))
    except KeyError as exc:
        return _fail(f"missing key {exc.args[0] if exc.args else exc}")
    except (InfeasibleError, ValueError, TypeError, OSError) as exc:
        return _fail(str(exc) or type(exc).__name__)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
