"""The ``globalmatch trinocular`` subcommand (file I/O only).

``globalmatch trinocular``
    ``globalmatch trinocular a.png b.png c.png --cameras P1.txt P2.txt P3.txt [--points p1.txt
    p2.txt p3.txt] [--features N] [--band PX] [--weight L] [--patch N] [--time-limit S]
    [--out triplets.csv] [--plot picture.png] [--json]``

    Calibrated trinocular matching (:func:`globalmatch.images.three_view.match_trinocular`): the
    matchings of views 1-2 and 2-3 and the implied one of views 1-3, solved globally with a
    proven lower bound. Cameras are 3 x 4 projection matrices in text files; points are text
    lists of ``x y`` (default: Shi-Tomasi corners).

The handler returns an exit code and raises ValueError / TypeError / OSError for bad input; the
main command line turns those into one error line and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

__all__ = ["add_parser"]


def add_parser(commands: Any) -> None:
    """Add ``trinocular`` to an argparse subparsers object."""
    tri = commands.add_parser(
        "trinocular",
        help="match three calibrated views globally (P12, P23 and the implied P13)",
        description=(
            "Match three views with known cameras: epipolar bands, epipolar distance + patch "
            "correlation, and the third view's consistency through P13 = P12 P23, solved to "
            "proven optimality (Lagrangian bound + branch-and-bound)."
        ),
    )
    tri.add_argument("images", nargs=3, metavar="IMAGE", help="the three views, in chain order")
    tri.add_argument(
        "--cameras", nargs=3, required=True, metavar="P",
        help="three text files, each a 3 x 4 projection matrix",
    )  # fmt: skip
    tri.add_argument(
        "--points", nargs=3, metavar="TXT",
        help="three text files of feature points 'x y' (default: detect corners)",
    )  # fmt: skip
    tri.add_argument("--features", type=int, default=600, metavar="N",
                     help="corners detected per image without --points (default 600)")  # fmt: skip
    tri.add_argument("--band", type=float, default=1.0, metavar="PX",
                     help="epipolar band half-width in px (default 1.0)")  # fmt: skip
    tri.add_argument("--weight", type=float, default=1.0,
                     help="weight of the correlation term (default 1.0; 0 = geometry only)")  # fmt: skip
    tri.add_argument("--patch", type=int, default=11, help="odd patch side (default 11)")
    tri.add_argument("--time-limit", type=float, default=None, metavar="S",
                     help="seconds for the exact solve (the best matching and its bound are "
                          "reported at the limit)")  # fmt: skip
    tri.add_argument("--out", help="write the triplets here (CSV: a,b,c,x1,y1,x2,y2,x3,y3)")
    tri.add_argument("--plot", metavar="PNG", help="save the triplets over the three views")
    tri.add_argument("--json", action="store_true", help="print a JSON summary")
    tri.set_defaults(func=_cmd_trinocular)


def _cmd_trinocular(args: argparse.Namespace) -> int:
    from globalmatch.cli._common import read_image, read_matrix
    from globalmatch.images.three_view import match_trinocular
    from globalmatch.io import read_points

    tic = time.perf_counter()
    images = [read_image(p, f"images[{v}]") for v, p in enumerate(args.images)]
    cameras = [read_matrix(p, (3, 4), f"--cameras[{v}]") for v, p in enumerate(args.cameras)]
    points = None
    if args.points:
        points = [read_points(p, dim=2) for p in args.points]
    res = match_trinocular(
        images,
        cameras=cameras,
        points=points,
        n_points=args.features,
        max_distance=args.band,
        weight=args.weight,
        patch_size=args.patch,
        time_limit=args.time_limit,
    )
    total = time.perf_counter() - tic
    r = res.result
    t = res.triplets
    if args.out:
        p = res.points
        table = np.column_stack([t, p[0][t[:, 0]], p[1][t[:, 1]], p[2][t[:, 2]]])
        np.savetxt(
            args.out,
            table,
            delimiter=",",
            header="a,b,c,x1,y1,x2,y2,x3,y3",
            comments="",
            fmt=["%d"] * 3 + ["%.6g"] * 6,
        )
    if args.plot:
        from globalmatch.plotting import plot_trinocular

        plot_trinocular(
            images,
            res.points,
            t,
            title=f"{len(t)} triplets ({r.status}, gap {r.gap:.2g})",
            path=args.plot,
        )
    summary = {
        "features": [len(p) for p in res.points],
        "candidates": [len(res.problem.cost12), len(res.problem.cost23)],
        "chains": len(res.problem.triplet_cost),
        "pairs12": len(res.pairs12),
        "pairs23": len(res.pairs23),
        "triplets": len(t),
        "status": r.status,
        "objective": r.objective,
        "lower_bound": r.lower_bound,
        "gap": r.gap,
        "nodes": r.nodes,
        "stage_times": {"solve": r.time, "total": total},
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"{len(t)} triplets, {len(res.pairs12)} + {len(res.pairs23)} pairs from "
            f"{' x '.join(str(len(p)) for p in res.points)} features; {r.status} "
            f"(objective {r.objective:.6g}, lower bound {r.lower_bound:.6g}, {r.nodes} nodes); "
            f"solve {r.time:.3f} s, total {total:.3f} s"
        )
        for what, path in (("triplets", args.out), ("picture", args.plot)):
            if path:
                print(f"  {what}: {path}")
    return 0
