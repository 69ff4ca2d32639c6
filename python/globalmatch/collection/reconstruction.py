"""Incremental reconstruction from a collection's COLMAP database (pycolmap), and its picture."""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from typing import Any

import numpy as np

from globalmatch.collection.database import import_pycolmap

__all__ = ["Reconstruction", "mapper_options", "plot_reconstruction", "reconstruct"]


@dataclass(frozen=True)
class Reconstruction:
    """The largest model of :func:`reconstruct`.

    Attributes
    ----------
    n_images : int
        Images in the database.
    n_registered : int
        Images registered in the largest model.
    n_points3D : int
        Its 3D points.
    mean_reprojection_error : float
        Its mean reprojection error, px.
    mean_track_length : float
        Mean number of images that see a 3D point.
    n_models : int
        Models the mapper made.
    path : str
        The folder holding ``cameras.bin``, ``images.bin``, ``points3D.bin`` (and the
        picture, when drawn).
    picture : str or None
        The picture of the cameras and points.
    model : pycolmap.Reconstruction
        The model itself.
    attempts : int
        Mapper runs made (see ``attempts`` of :func:`reconstruct`).
    random_seed : int
        The mapper's seed of the run that made this model.
    """

    n_images: int
    n_registered: int
    n_points3D: int
    mean_reprojection_error: float
    mean_track_length: float
    n_models: int
    path: str
    picture: str | None
    model: Any
    attempts: int = 1
    random_seed: int = 0

    @property
    def registered_fraction(self) -> float:
        """``n_registered / n_images``."""
        return self.n_registered / max(self.n_images, 1)

    def report(self) -> str:
        """One line."""
        return (
            f"{self.n_registered} of {self.n_images} images registered "
            f"({100 * self.registered_fraction:.0f} %), {self.n_points3D} 3D points, mean "
            f"reprojection error {self.mean_reprojection_error:.3f} px, mean track length "
            f"{self.mean_track_length:.1f}; model in {self.path}"
            + (f" (mapper run {self.attempts} times)" if self.attempts > 1 else "")
        )


def mapper_options(**overrides: Any) -> Any:
    """pycolmap's ``IncrementalPipelineOptions`` with the defaults of :func:`reconstruct`.

    COLMAP's defaults, except that the focal length may reach 100 times the image size
    (``max_focal_length_ratio``, COLMAP: 10): sequences filmed from afar with a long lens
    (CMU hotel, near-orthographic) have focal lengths past 10 times the image size, and
    COLMAP rejects their cameras as bogus otherwise; and one thread (``num_threads``,
    COLMAP: all cores), so that the same database gives the same model: the multi-threaded
    bundle adjustment sums in an order that varies, and on near-degenerate collections the
    model hangs on it (CMU hotel, 10 frames: 10 registered with 673 points on one thread,
    6 without any point on two; 101 frames: 2383 or 2474 points from one database). Pass
    ``num_threads=2`` (or more) here for speed. ``overrides`` set other fields
    (``"mapper.init_min_tri_angle"`` style names reach the nested options).
    """
    pc = import_pycolmap()
    opts = pc.IncrementalPipelineOptions()
    opts.max_focal_length_ratio = 100.0
    opts.num_threads = 1
    opts.random_seed = 0
    for name, value in overrides.items():
        target = opts
        *path, last = name.split(".")
        for part in path:
            target = getattr(target, part)
        if not hasattr(target, last):
            raise TypeError(f"pycolmap's IncrementalPipelineOptions has no option {name!r}")
        setattr(target, last, value)
    return opts


def reconstruct(
    database: str | os.PathLike[str],
    image_path: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    options: Any = None,
    picture: bool = True,
    attempts: int = 3,
) -> Reconstruction:
    """Run pycolmap's incremental mapper on a COLMAP database; keep the largest model.

    Parameters
    ----------
    database : path
        A database written by :func:`~globalmatch.collection.match_collection` (or COLMAP).
    image_path : path
        The folder the image names are relative to (colours are read from the images).
    output : path
        The folder for the largest model's ``cameras.bin``, ``images.bin`` and
        ``points3D.bin`` and ``reconstruction.png``.
    options : pycolmap.IncrementalPipelineOptions, optional
        Default: :func:`mapper_options`.
    picture : bool, default True
        Draw the cameras and points (``reconstruction.png``).
    attempts : int, default 3
        Mapper runs at most. The incremental mapper is randomised (its RANSAC steps) and on
        near-degenerate collections its outcome hangs on the seed: on CMU hotel (101
        frames, a near-orthographic camera) one seed registers all the frames and the next
        only 3, for the same matches. When the largest model holds fewer than half of the
        images, or fewer than 10 points per image, the mapper runs again with the next seed
        (``options.random_seed + 1``, ...) and the largest sound model of all the runs is
        kept. Deterministic for given options (on one thread, the default).

    Returns
    -------
    Reconstruction

    Raises
    ------
    ValueError
        No model could be made (too few matches, or no initial pair).
    """
    pc = import_pycolmap()
    out = os.fspath(output)
    os.makedirs(out, exist_ok=True)
    db = pc.Database.open(os.fspath(database))
    try:
        n_images = int(db.num_images())
    finally:
        db.close()
    opts = options if options is not None else mapper_options()
    if isinstance(attempts, bool) or not isinstance(attempts, int) or attempts < 1:
        raise ValueError(f"`attempts` must be an int >= 1, got {attempts!r}")
    seed0 = int(opts.random_seed) if int(opts.random_seed) >= 0 else 0
    best, best_seed, n_models, runs = None, seed0, 0, 0
    for t in range(attempts):
        opts.random_seed = seed0 + t
        runs += 1
        with tempfile.TemporaryDirectory(dir=out) as models:
            recs = pc.incremental_mapping(os.fspath(database), os.fspath(image_path), models, opts)
        for r in recs.values():
            if best is None or _rank(r, n_images) > _rank(best, n_images):
                best, best_seed, n_models = r, seed0 + t, len(recs)
        if best is not None and _sound(best, n_images):
            break
    opts.random_seed = seed0
    if best is None:
        raise ValueError(
            f"the mapper made no model from {os.fspath(database)}: too few verified matches, "
            "or no initial image pair with enough baseline"
        )
    best.write(out)
    pic = None
    if picture:
        pic = os.path.join(out, "reconstruction.png")
        plot_reconstruction(best, path=pic)
    return Reconstruction(
        n_images=n_images,
        n_registered=int(best.num_reg_images()),
        n_points3D=int(best.num_points3D()),
        mean_reprojection_error=float(best.compute_mean_reprojection_error()),
        mean_track_length=float(best.compute_mean_track_length()),
        n_models=n_models,
        path=out,
        picture=pic,
        model=best,
        attempts=runs,
        random_seed=best_seed,
    )


def _sound(model: Any, n_images: int) -> bool:
    """The model holds at least half of the images, with at least 10 points per image (a
    model of cameras without points is a failed run)."""
    reg = int(model.num_reg_images())
    return 2 * reg >= n_images and int(model.num_points3D()) >= 10 * reg


def _rank(model: Any, n_images: int) -> tuple[bool, int, int]:
    """Sound models first, then more images, then more points."""
    return (_sound(model, n_images), int(model.num_reg_images()), int(model.num_points3D()))


def plot_reconstruction(
    model: Any, *, path: str | None = None, max_points: int = 20000, title: str | None = None
) -> Any:
    """The 3D points (in their colours) and the camera centres of a pycolmap model, seen
    from above and from the side; saved to ``path`` when given. Returns the figure."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    pts = np.array([p.xyz for p in model.points3D.values()]).reshape(-1, 3)
    col = np.array([p.color for p in model.points3D.values()]).reshape(-1, 3) / 255.0
    if len(pts) > max_points:
        keep = np.random.default_rng(0).choice(len(pts), max_points, replace=False)
        pts, col = pts[keep], col[keep]
    ids = sorted(model.reg_image_ids())
    centres = np.array([model.images[i].projection_center() for i in ids]).reshape(-1, 3)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
    if len(pts) >= 3:
        mean = np.median(pts, axis=0)
        _, _, vt = np.linalg.svd(pts - mean, full_matrices=False)
        q, c = (pts - mean) @ vt.T, (centres - mean) @ vt.T
        lo, hi = np.percentile(q, [1, 99], axis=0)
        inside = np.all((q >= lo) & (q <= hi), axis=1)
        q, col = q[inside], col[inside]
        # Left: the points on their two main axes (the scene as the cameras see it, for a
        # sequence looking at an object); right: the cameras and points from above (the
        # points' first and third axes).
        axes[0].scatter(q[:, 0], -q[:, 1], s=2, c=col)
        axes[0].set_title("3D points (their two main axes)")
        axes[1].scatter(q[:, 0], q[:, 2], s=1, c=col, label="3D points")
        axes[1].plot(c[:, 0], c[:, 2], "r.-", ms=4, lw=0.6, label="camera centres, in order")
        axes[1].set_title("cameras and points from above")
        axes[1].legend(loc="best", fontsize=8)
    for ax in axes:
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(
        title
        or f"{len(ids)} cameras, {model.num_points3D()} points, mean reprojection error "
        f"{model.compute_mean_reprojection_error():.2f} px"
    )
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig
