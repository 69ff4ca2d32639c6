"""``globalmatch demo``: the Motorcycle stereo demo."""

from __future__ import annotations

import argparse
from typing import Any

from globalmatch.cli._common import UsageError, positive_int

__all__ = ["add_parser"]


def add_parser(commands: Any) -> None:
    """Add ``demo`` to an argparse subparsers object."""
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
        type=positive_int,
        default=None,
        metavar="N",
        help="corners detected per image (default: the demo's own, see globalmatch.demo.run_demo)",
    )
    demo.set_defaults(func=_cmd_demo)


def _cmd_demo(args: argparse.Namespace) -> int:
    try:
        from globalmatch.demo import run_demo
    except ImportError as exc:
        raise UsageError(
            f"the demo needs the optional image dependencies ({exc}); "
            'install them with: pip install "globalmatch[images]"'
        ) from None
    options = {} if args.features is None else {"n_features": args.features}
    run_demo(plot=args.plot, **options)
    return 0
