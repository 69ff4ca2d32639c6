"""The ``globalmatch`` command line: argument parsing and file I/O only.

Subcommands:

``globalmatch solve problem.npz [--k N] [--constraint k|rows|free] [--maximize] [--out matches.csv] [--json]``
    Solve a linear assignment problem stored in an ``.npz`` archive holding either a dense
    ``cost`` (and optionally a boolean ``support`` of the same shape), or a sparse cost as
    ``shape`` (2 ints), ``rows``, ``cols`` and ``values``. Prints the status, the objective
    and the matched pairs as ``row,col,cost`` lines (one JSON object with ``--json``);
    ``--out`` writes the pairs to a CSV file instead.

``globalmatch register source.ply target.ply [--out transform.txt] [--json]`` (and ``register2d``)
    Rigid 3D (affine 2D) registration from any initial pose; prints the transform and the
    status (see ``globalmatch.cli.cmd_register``).

``globalmatch match left.png right.png [--fundamental F.txt | --rectified] [--band PX] [--max-disparity D] [--k N|auto|knee|max] [--out matches.csv] [--plot matches.png]``
    Globally optimal correlation matches between two images (:func:`globalmatch.images.two_view.match_images`).
    Writes ``x1,y1,x2,y2,score`` rows, a picture of the matches and, with ``--curve``, of the
    optimal value curve.

``globalmatch track frame*.png --out tracks.npz [--ply cloud.ply] [--plot cloud.png]``
    Match consecutive frames, chain the matches into tracks, drop tracks far from the rank-3
    subspace and reconstruct them by Tomasi-Kanade factorization (orthographic).

``globalmatch trinocular a.png b.png c.png --cameras P1.txt P2.txt P3.txt [--points ...] [--out triplets.csv] [--plot triplets.png]``
    Calibrated trinocular matching, solved to proven optimality
    (:func:`globalmatch.images.three_view.match_trinocular`; see ``globalmatch.cli.cmd_trinocular``).

``globalmatch match-collection IMAGES... --database out.db [--pairs sequential:10|exhaustive|retrieval:K] [--scheduler ADDR [--tls-ca-file PEM --tls-cert PEM --tls-key PEM]] [--workers N] [--reconstruct DIR]``
    The chosen pairs of an image collection matched on Dask into a COLMAP database,
    resumable, optionally reconstructed (:func:`globalmatch.collection.match_collection`;
    needs the ``distributed`` extra). The local cluster listens on 127.0.0.1 only; a shared
    cluster may speak TLS (``tls://`` addresses, certificates given by the ``--tls-*``
    options).

``globalmatch demo [--plot PATH | --no-plot] [--features N] [--json] [--stereo]``
    Match scikit-image's astronaut picture to a view of it from a camera turned 50 degrees, by
    guided global matching and by OpenCV SIFT + ratio test + RANSAC, count the correct matches
    of each against the known homography and save a figure (needs the ``images`` extra;
    ``--json`` prints one JSON object, ``--stereo`` runs the Motorcycle stereo pair).

Bad files or arguments print one line ``globalmatch: error: ...`` on stderr and exit with code 2.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import globalmatch
from globalmatch.cli import (
    cmd_demo,
    cmd_match,
    cmd_match_collection,
    cmd_register,
    cmd_solve,
    cmd_track,
    cmd_trinocular,
)
from globalmatch.cli._common import PROG, Parser, UsageError, fail
from globalmatch.errors import InfeasibleError

__all__ = ["main"]


def _build_parser() -> Parser:
    parser = Parser(
        prog=PROG,
        description="Globally optimal sparse correspondences.",
    )
    parser.add_argument(
        "--version", action="version", version=f"%(prog)s {globalmatch.__version__}"
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    for command in (cmd_solve, cmd_match, cmd_track, cmd_demo, cmd_register, cmd_trinocular):
        command.add_parser(commands)
    cmd_match_collection.add_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        return fail(str(exc))
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else 0
    try:
        return int(args.func(args))
    except UsageError as exc:
        return fail(str(exc))
    except KeyError as exc:
        return fail(f"missing key {exc.args[0] if exc.args else exc}")
    except (InfeasibleError, ValueError, TypeError, OSError) as exc:
        return fail(str(exc) or type(exc).__name__)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
