"""Frame-to-frame multi-object tracking with gated assignment, the way SORT and ByteTrack do it.

Each frame, the tracks' predicted boxes are matched to the new detections by

    cost, x, y = lapjv(1 - IoU, extend_cost=True, cost_limit=1 - min_iou)

(``x[i]``: the detection of track ``i``, or -1; ``y[j]``: the track of detection ``j``, or -1),
which is the free assignment problem ``min sum (cost - cost_limit)``: a track and a detection
are paired only if they overlap by more than ``min_iou``, and the total overlap is best.
Unmatched detections start new tracks; tracks unmatched for ``max_age`` frames end.
``globalmatch.compat.lapjv`` is a drop-in for ``lap.lapjv`` (same call, same answer), so the
only change from a SORT-style tracker is the import line.

The sequence is synthetic, with ground-truth identities: boxes moving at constant velocity
(bouncing off the borders, so tracks cross), detections jittered, some missed, some spurious.
The script prints the ID accuracy (the fraction of true detections whose track is the one
matched to their object, under the best one-to-one map between objects and tracks: the
recall of IDF1) and saves a plot of the tracks.

Run from the repository root::

    python examples/tracking.py                          # 300 frames, 40 objects
    python examples/tracking.py --frames 100 --plot tracks.png --seed 3
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from globalmatch.compat import lapjv, linear_sum_assignment

WIDTH, HEIGHT = 1920.0, 1080.0


# --------------------------------------------------------------------------------------------
# a synthetic sequence with ground truth


@dataclass(frozen=True)
class Frame:
    """The detections of one frame: boxes ``(x1, y1, x2, y2)`` and the object each comes
    from (-1 for a spurious detection)."""

    boxes: np.ndarray
    gt_ids: np.ndarray


def make_sequence(
    n_objects: int = 40,
    n_frames: int = 300,
    *,
    miss: float = 0.1,
    spurious: float = 2.0,
    jitter: float = 2.0,
    seed: int = 0,
) -> list[Frame]:
    """Boxes of 30-90 px moving at 2-8 px per frame, bouncing off the image borders;
    each is detected with probability ``1 - miss`` (corners jittered by ``jitter`` px), and
    ``spurious`` false detections per frame on average (Poisson) are added. Seeded."""
    rng = np.random.default_rng(seed)
    size = rng.uniform(30, 90, (n_objects, 2))
    pos = rng.random((n_objects, 2)) * ([WIDTH, HEIGHT] - size)
    speed = rng.uniform(2, 8, n_objects)
    angle = rng.uniform(0, 2 * np.pi, n_objects)
    vel = np.column_stack([np.cos(angle), np.sin(angle)]) * speed[:, None]
    frames = []
    for _ in range(n_frames):
        pos = pos + vel
        for axis, limit in ((0, WIDTH), (1, HEIGHT)):
            out = (pos[:, axis] < 0) | (pos[:, axis] + size[:, axis] > limit)
            vel[out, axis] *= -1
            pos[:, axis] = np.clip(pos[:, axis], 0, limit - size[:, axis])
        seen = np.flatnonzero(rng.random(n_objects) >= miss)
        boxes = np.hstack([pos[seen], pos[seen] + size[seen]])
        boxes = boxes + rng.normal(0, jitter, boxes.shape)
        n_false = rng.poisson(spurious)
        corner = rng.random((n_false, 2)) * [WIDTH - 90, HEIGHT - 90]
        false = np.hstack([corner, corner + rng.uniform(30, 90, (n_false, 2))])
        all_boxes = np.vstack([boxes, false])
        gt = np.r_[seen, np.full(n_false, -1)]
        order = rng.permutation(len(gt))  # detectors report in no particular order
        frames.append(Frame(all_boxes[order], gt[order].astype(np.int64)))
    return frames


# --------------------------------------------------------------------------------------------
# the tracker


def iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection over union of every box of ``a`` (rows) with every box of ``b``."""
    x1 = np.maximum(a[:, None, 0], b[None, :, 0])
    y1 = np.maximum(a[:, None, 1], b[None, :, 1])
    x2 = np.minimum(a[:, None, 2], b[None, :, 2])
    y2 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter / (area_a[:, None] + area_b[None, :] - inter)


@dataclass
class Track:
    track_id: int
    box: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(4))
    missed: int = 0

    def predict(self) -> np.ndarray:
        return self.box + self.velocity * (self.missed + 1)


def track(
    frames: list[Frame], *, min_iou: float = 0.3, max_age: int = 5, solver=lapjv
) -> list[np.ndarray]:
    """The track id of every detection of every frame (one array per frame).

    ``solver`` is called as ``solver(cost, extend_cost=True, cost_limit=1 - min_iou)``, like
    ``lap.lapjv`` in SORT; pass ``lap.lapjv`` itself to compare.
    """
    tracks: list[Track] = []
    next_id = 0
    ids_per_frame = []
    for frame in frames:
        dets = frame.boxes
        ids = np.full(len(dets), -1, dtype=np.int64)
        if tracks and len(dets):
            predicted = np.array([t.predict() for t in tracks])
            cost = 1.0 - iou(predicted, dets)
            _, x, _ = solver(cost, extend_cost=True, cost_limit=1.0 - min_iou)
        else:
            x = np.full(len(tracks), -1)
        for t, j in zip(tracks, x):
            if j >= 0:
                # The per-frame velocity over the frames since the last update, smoothed.
                step = (dets[j] - t.box) / (t.missed + 1)
                t.velocity = 0.5 * t.velocity + 0.5 * step
                t.box, t.missed = dets[j], 0
                ids[j] = t.track_id
            else:
                t.missed += 1
        tracks = [t for t in tracks if t.missed <= max_age]
        for j in np.flatnonzero(ids < 0):
            tracks.append(Track(next_id, dets[j]))
            ids[j] = next_id
            next_id += 1
        ids_per_frame.append(ids)
    return ids_per_frame


# --------------------------------------------------------------------------------------------
# evaluation and plot


def id_accuracy(frames: list[Frame], ids_per_frame: list[np.ndarray]) -> float:
    """Fraction of true detections whose track is the one matched to their object, under the
    one-to-one map between objects and tracks that agrees most (the recall of IDF1)."""
    gt = np.concatenate([f.gt_ids for f in frames])
    ids = np.concatenate(ids_per_frame)
    true = gt >= 0
    gt, ids = gt[true], ids[true]
    _, gt_index = np.unique(gt, return_inverse=True)
    _, id_index = np.unique(ids, return_inverse=True)
    counts = np.zeros((gt_index.max() + 1, id_index.max() + 1))
    np.add.at(counts, (gt_index, id_index), 1)
    rows, cols = linear_sum_assignment(counts, maximize=True)
    return float(counts[rows, cols].sum() / len(gt))


def plot_tracks(frames: list[Frame], ids_per_frame: list[np.ndarray], path: Path) -> None:
    """Box centres joined along each track, one colour per track (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    centres: dict[int, list[tuple[int, float, float]]] = {}
    for t, (frame, ids) in enumerate(zip(frames, ids_per_frame)):
        cx = (frame.boxes[:, 0] + frame.boxes[:, 2]) / 2
        cy = (frame.boxes[:, 1] + frame.boxes[:, 3]) / 2
        for k, track_id in enumerate(ids.tolist()):
            centres.setdefault(track_id, []).append((t, float(cx[k]), float(cy[k])))
    fig, ax = plt.subplots(figsize=(9.6, 5.4), dpi=100)
    cmap = plt.get_cmap("tab20")
    for track_id, points in centres.items():
        if len(points) < 3:  # spurious detections: a track of a frame or two
            continue
        _, xs, ys = zip(*points)
        ax.plot(xs, ys, "-", lw=1.2, color=cmap(track_id % 20))
        ax.text(xs[-1], ys[-1], str(track_id), fontsize=6, color=cmap(track_id % 20))
    ax.set_xlim(0, WIDTH)
    ax.set_ylim(HEIGHT, 0)
    ax.set_aspect("equal")
    ax.set_title(f"{len(frames)} frames, tracks of box centres (globalmatch.compat.lapjv)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> float:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--objects", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--min-iou", type=float, default=0.3)
    parser.add_argument("--plot", type=Path, default=Path("tracks.png"))
    args = parser.parse_args(argv)

    frames = make_sequence(args.objects, args.frames, seed=args.seed)
    ids = track(frames, min_iou=args.min_iou)
    accuracy = id_accuracy(frames, ids)
    lengths = np.bincount(np.concatenate(ids))
    n_true = sum(int((f.gt_ids >= 0).sum()) for f in frames)
    print(
        f"{args.frames} frames, {args.objects} objects, {n_true} true detections; "
        f"{int((lengths >= 3).sum())} tracks of 3 detections or more "
        f"({int((lengths < 3).sum())} shorter ones, from spurious detections)"
    )
    print(f"ID accuracy: {accuracy:.3f}")
    plot_tracks(frames, ids, args.plot)
    print(f"plot: {args.plot}")
    return accuracy


if __name__ == "__main__":
    main()
