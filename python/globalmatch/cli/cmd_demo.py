"""``globalmatch demo``: wide-baseline matching against OpenCV on a picture that scikit-image
ships, scored against the known homography (:mod:`globalmatch.demo`)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from globalmatch.cli._common import UsageError, positive_int

__all__ = ["add_parser"]


def add_parser(commands: Any) -> None:
    """Add ``demo`` to an argparse subparsers object."""
    demo = commands.add_parser(
        "demo",
        help="wide-baseline matching against OpenCV, scored by ground truth (needs the images "
        "extra)",
        description=(
            "Match scikit-image's astronaut picture to its view at 50 degrees (a known "
            "homography) with globalmatch's guided global matching and with OpenCV's SIFT + "
            "ratio test + RANSAC, on the same keypoints; count the correct matches of each "
            "(transfer error <= 3 px), print a table and save a picture. --stereo runs the "
            "rectified Motorcycle stereo demo (global against greedy correlation matching)."
        ),
    )
    demo.add_argument(
        "--plot",
        default="globalmatch_demo.png",
        metavar="PATH",
        help="where to save the picture (default: globalmatch_demo.png)",
    )
    demo.add_argument("--no-plot", action="store_true", help="save no picture")
    demo.add_argument(
        "--features",
        type=positive_int,
        default=None,
        metavar="N",
        help="keypoints per image (default: 2000; with --stereo 1000 corners)",
    )
    demo.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object on stdout (progress goes to stderr)",
    )
    demo.add_argument(
        "--stereo",
        action="store_true",
        help="the Motorcycle stereo demo instead (global against greedy matching)",
    )
    demo.set_defaults(func=_cmd_demo)


def _cmd_demo(args: argparse.Namespace) -> int:
    try:
        from globalmatch.demo import run_demo, run_stereo_demo
    except ImportError as exc:
        raise UsageError(
            f"the demo needs the optional image dependencies ({exc}); "
            'install them with: pip install "globalmatch[images]"'
        ) from None
    options = {} if args.features is None else {"n_features": args.features}
    plot = None if args.no_plot else args.plot
    if args.stereo:
        metrics = run_stereo_demo(plot=plot, verbose=not args.json, **options)
    else:
        metrics = run_demo(plot=plot, verbose=not args.json, progress=args.json, **options)
    if args.json:
        sys.stdout.write(json.dumps(metrics) + "\n")
    return 0
