"""``globalmatch match-collection``: the chosen pairs of a collection, on Dask, into a COLMAP
database; optionally a reconstruction."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from globalmatch.cli._common import UsageError, positive_int

__all__ = ["add_parser"]


def add_parser(commands: Any) -> None:
    """Add ``match-collection`` to an argparse subparsers object."""
    p = commands.add_parser(
        "match-collection",
        help="match the pairs of an image collection on Dask into a COLMAP database",
        description=(
            "Compute SIFT features once per image, match the chosen pairs by guided global "
            "matching on Dask (a local cluster by default, or --scheduler), and write "
            "cameras, images, keypoints, descriptors, matches and two-view geometries to a "
            "COLMAP database. Running again on the same database skips the finished pairs. "
            "The images are taken in the order given."
        ),
    )
    p.add_argument("images", nargs="+", help="the images, in order")
    p.add_argument("--database", required=True, metavar="DB", help="COLMAP database (out.db)")
    p.add_argument(
        "--pairs",
        default="sequential:10",
        metavar="SPEC",
        help="sequential:W (each image with its next W; default sequential:10), exhaustive, "
        "or retrieval:K (the K most similar images by a bag of visual words)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="a Dask scheduler address (tcp://host:8786, tls://host:8786) or scheduler file",
    )
    p.add_argument(
        "--tls-ca-file", metavar="PEM", help="TLS: the CA certificate of the cluster (--scheduler)"
    )
    p.add_argument("--tls-cert", metavar="PEM", help="TLS: this client's certificate")
    p.add_argument(
        "--tls-key", metavar="PEM", help="TLS: this client's private key (if not in --tls-cert)"
    )
    p.add_argument(
        "--dashboard",
        metavar="ADDR",
        help="serve the local cluster's dashboard at ADDR, e.g. 127.0.0.1:8787 (needs bokeh; "
        "default: none)",
    )
    p.add_argument(
        "--workers", type=positive_int, metavar="N", help="local worker processes (one per core)"
    )
    p.add_argument(
        "--reconstruct",
        metavar="DIR",
        help="run pycolmap's incremental mapper; write the largest model (cameras.bin, "
        "images.bin, points3D.bin) and reconstruction.png in DIR",
    )
    p.add_argument("--matches-file", metavar="NPZ", help="also write the matches to an npz file")
    p.add_argument("--cache", metavar="DIR", help="feature cache (default: DB.features)")
    p.add_argument(
        "--features", type=positive_int, default=2000, metavar="N", help="per image (2000)"
    )
    p.add_argument("--descriptor", choices=("sift", "orb"), default="sift")
    p.add_argument(
        "--model", choices=("auto", "homography", "fundamental"), default="fundamental",
        help="two-view model of the guided matcher (fundamental)",
    )  # fmt: skip
    p.add_argument("--chunk-size", type=positive_int, metavar="N", help="pairs per task")
    p.add_argument("--send-bytes", action="store_true", help="send the image bytes to the workers")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--no-track-check",
        action="store_true",
        help="keep the inlier matches that put two keypoints of one image into one track",
    )
    p.set_defaults(func=_cmd_match_collection)


def _cmd_match_collection(args: argparse.Namespace) -> int:
    try:
        from globalmatch.collection import match_collection, reconstruct
    except ImportError as exc:  # pragma: no cover - the package itself is there
        raise UsageError(str(exc)) from None
    for t, path in enumerate(args.images):
        if not os.path.exists(path):
            raise ValueError(f"images[{t}]: no such file: {path}")
    security = _security(args)
    written = [0]

    def count(pair: tuple[int, int], record: dict[str, Any]) -> None:
        written[0] += 1

    try:
        summary = match_collection(
            args.images,
            database=args.database,
            pairs=args.pairs,
            scheduler=args.scheduler,
            n_workers=args.workers,
            matches_file=args.matches_file,
            cache_dir=args.cache,
            send_bytes=args.send_bytes,
            chunk_size=args.chunk_size,
            descriptor=args.descriptor,
            n_points=args.features,
            model=args.model,
            progress=not args.no_progress,
            consistent_tracks=not args.no_track_check,
            callback=count,
            security=security,
            dashboard=args.dashboard,
        )
    except ImportError as exc:
        raise UsageError(str(exc)) from None
    except KeyboardInterrupt:  # outside the run (the cluster's start or close)
        return _interrupted(written[0], args.database)
    if summary.status == "interrupted":
        return _interrupted(summary.n_done, args.database)
    print(summary.report())
    if args.matches_file:
        print(f"matches: {args.matches_file}")
    if args.reconstruct:
        rec = reconstruct(args.database, summary.image_root, args.reconstruct)
        print(rec.report())
        print(f"picture: {rec.picture}")
    return 0


def _interrupted(n_written: int, database: str) -> int:
    print(
        f"interrupted: {n_written} pairs written to {database} by this run; run the same "
        "command again to match the rest",
        file=sys.stderr,
    )
    return 130


def _security(args: argparse.Namespace) -> Any:
    """A ``distributed.Security`` from the --tls-* options (None without them)."""
    files = {"--tls-ca-file": args.tls_ca_file, "--tls-cert": args.tls_cert,
             "--tls-key": args.tls_key}  # fmt: skip
    if not any(files.values()):
        return None
    for option in ("--tls-ca-file", "--tls-cert"):
        if not files[option]:
            raise UsageError(f"TLS needs {option} (with --tls-ca-file, --tls-cert, --tls-key)")
    for option, path in files.items():
        if path and not os.path.isfile(path):
            raise ValueError(f"{option}: no such file: {path}")
    from distributed import Security

    return Security(
        tls_ca_file=args.tls_ca_file,
        tls_client_cert=args.tls_cert,
        tls_client_key=args.tls_key,
        require_encryption=True,
    )
