"""``globalmatch track``: tracks through a sequence and their factorization."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from globalmatch.cli._common import k_value, positive_int, read_image

__all__ = ["add_parser"]


def add_parser(commands: Any) -> None:
    """Add ``track`` to an argparse subparsers object."""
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
    track.add_argument("--k", type=k_value, default="auto", metavar="N|auto|knee|max")
    track.add_argument("--min-correlation", type=float, default=0.8, metavar="T")
    track.add_argument(
        "--features", type=positive_int, default=500, metavar="N", help="per frame (500)"
    )
    track.add_argument("--patch", type=positive_int, default=7, metavar="N", help="patch side")
    track.add_argument(
        "--max-residual",
        type=float,
        default=None,
        metavar="PX",
        help="drop tracks farther than this from the rank-3 fit (default: a robust rule)",
    )
    track.add_argument("--no-progress", action="store_true", help="no progress bar")
    track.set_defaults(func=_cmd_track)


def _cmd_track(args: argparse.Namespace) -> int:
    from globalmatch.images.sequence import (
        factorize,
        match_sequence,
        reject_outlier_tracks,
        track_matrix,
    )
    from globalmatch.io import write_ply

    frames = [read_image(path, f"frames[{f}]") for f, path in enumerate(args.frames)]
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
