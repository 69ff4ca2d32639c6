"""Image collections on Dask into a COLMAP database: CMU hotel, scaling, COLMAP's matcher.

Three parts (``--only hotel,peer,scaling`` to pick; all by default):

- ``hotel``: the 101 CMU hotel frames, ``match_collection(pairs="sequential:5")`` on the
  default local cluster (one worker process per core), then ``reconstruct`` (pycolmap's
  incremental mapper with globalmatch's defaults): registered fraction, mean reprojection
  error, 3D points, times.
- ``peer``: COLMAP's own matcher on the same features: the hotel database's cameras, images,
  keypoints and descriptors copied, its matches and two-view geometries cleared, then
  ``pycolmap.match_sequential`` (overlap 5, no quadratic overlap: the same 490 pairs) with
  COLMAP's default SIFT matching and geometric verification, and the same mapper options.
- ``scaling``: 500 hotel pairs (sequential:5, plus the 10 first pairs six frames apart) on
  cached features, matched with 1 and then 2 local worker processes (fresh databases):
  the matching phase's wall time, the speed-up, and the scheduler overhead of the 2-worker
  run: ``1 - (time inside the matching tasks) /
  (wall time x workers)``, with the same 500 pairs matched in this process without Dask as
  a second measure (one BLAS thread, as in a worker).

Results go to ``benchmarks/results/bench_collection.json``. Each part runs once (minutes).
Data
from ``$GLOBALMATCH_DATA`` (or ``../shared/data`` beside the checkout). Re-run on a quiet
machine with::

    nice python benchmarks/bench_collection.py            # ~6 min on 2 cores
    nice python benchmarks/bench_collection.py --only scaling
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

import harness
import peers
from harness import Table

SCRIPT = "bench_collection"


def data_dir() -> Path:
    path = harness.data_root()
    if not (path / "cmu_hotel" / "images").is_dir():
        sys.exit(f"no CMU hotel frames under {path} (set GLOBALMATCH_DATA)")
    return path


def hotel_frames() -> list[str]:
    root = data_dir() / "cmu_hotel" / "images"
    return [str(root / f"hotel.seq{k}.png") for k in range(101)]


def part_hotel(work: Path, n_workers: int | None) -> dict:
    from globalmatch.collection import match_collection, reconstruct

    db = work / "hotel.db"
    s, t_match = harness.timed(
        lambda: match_collection(
            hotel_frames(), database=db, pairs="sequential:5", n_workers=n_workers,
            cache_dir=work / "cache",
        )
    )  # fmt: skip
    print(s.report(), flush=True)
    shutil.copy(db, work / "hotel_mapped.db")
    rec, t_rec = harness.timed(
        lambda: reconstruct(work / "hotel_mapped.db", s.image_root, work / "hotel_model")
    )
    print(rec.report(), flush=True)
    return {
        "part": "hotel",
        "n_images": len(s.names),
        "n_pairs": len(s.image_pairs),
        "n_done": s.n_done,
        "n_failed": s.n_failed,
        "n_inliers": s.n_inliers,
        "n_workers": s.n_workers,
        "seconds_match_collection": t_match,
        "stage_times": s.stage_times,
        "task_time": s.task_time,
        "scheduler_overhead": s.scheduler_overhead,
        "registered": rec.n_registered,
        "registered_fraction": rec.registered_fraction,
        "points3D": rec.n_points3D,
        "mean_reprojection_error": rec.mean_reprojection_error,
        "mean_track_length": rec.mean_track_length,
        "seconds_reconstruct": t_rec,
        "mapper_attempts": rec.attempts,
        "mapper_seed": rec.random_seed,
        "track_check_dropped": s.n_dropped,
    }


def part_peer(work: Path) -> dict:
    import pycolmap

    from globalmatch.collection import reconstruct

    src = work / "hotel.db"
    if not src.is_file():
        sys.exit("the peer part needs the hotel part's database (run --only hotel,peer)")
    db_path = work / "colmap.db"
    shutil.copy(src, db_path)
    db = pycolmap.Database.open(str(db_path))
    db.clear_matches()
    db.clear_two_view_geometries()
    db.close()
    pairing = pycolmap.SequentialPairingOptions()
    pairing.overlap = 5
    pairing.quadratic_overlap = False
    _, t_match = harness.timed(
        lambda: pycolmap.match_sequential(
            str(db_path), pairing_options=pairing, device=pycolmap.Device.cpu
        )
    )
    db = pycolmap.Database.open(str(db_path))
    n_pairs = int(db.num_matched_image_pairs())
    n_inliers = int(db.num_inlier_matches())
    db.close()
    rec, t_rec = harness.timed(
        lambda: reconstruct(db_path, data_dir() / "cmu_hotel" / "images", work / "colmap_model")
    )
    print("COLMAP match_sequential:", rec.report(), flush=True)
    return {
        "part": "peer",
        "peer": f"pycolmap {pycolmap.__version__} match_sequential (overlap 5, CPU)",
        "n_pairs": n_pairs,
        "n_inliers": n_inliers,
        "seconds_match": t_match,
        "registered": rec.n_registered,
        "points3D": rec.n_points3D,
        "mean_reprojection_error": rec.mean_reprojection_error,
        "mean_track_length": rec.mean_track_length,
        "seconds_reconstruct": t_rec,
        "mapper_attempts": rec.attempts,
        "mapper_seed": rec.random_seed,
    }


def scaling_pairs() -> np.ndarray:
    from globalmatch.collection import select_pairs

    seq = select_pairs(101, "sequential:5")
    extra = np.array([(i, i + 6) for i in range(10)])
    return select_pairs(101, np.vstack([seq, extra]))


def part_scaling(work: Path) -> dict:
    from globalmatch.collection import match_collection
    from globalmatch.collection.tasks import extract_features, match_chunk

    frames = hotel_frames()
    pairs = scaling_pairs()
    assert len(pairs) == 500
    cache = work / "cache"
    cache.mkdir(exist_ok=True)
    # Features once (cached), so that the runs below time the matching.
    recs = [extract_features(t, f, str(cache)) for t, f in enumerate(frames)]
    out: dict = {"part": "scaling", "n_pairs": len(pairs)}
    for n in (1, 2):
        db = work / f"scaling_{n}.db"
        if db.exists():
            db.unlink()
        s = match_collection(frames, database=db, pairs=pairs, n_workers=n, cache_dir=cache)
        assert s.n_done == 500, s.report()
        out[f"matching_seconds_{n}"] = s.stage_times["matching"]
        out[f"task_seconds_{n}"] = s.task_time
        out[f"overhead_{n}"] = s.scheduler_overhead
        print(f"{n} worker(s): matching {s.stage_times['matching']:.2f} s, inside tasks "
              f"{s.task_time:.2f} s, overhead {100 * s.scheduler_overhead:.1f} %",
              flush=True)  # fmt: skip
    jobs = [(i, j, recs[i]["cache"], recs[j]["cache"]) for i, j in pairs.tolist()]
    # One BLAS thread, as in a Dask worker (its nanny sets OMP_NUM_THREADS=1 and the like).
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        _, out["serial_seconds"] = harness.timed(lambda: match_chunk(jobs, {}))
    out["speedup"] = out["matching_seconds_1"] / out["matching_seconds_2"]
    # Dask's overhead against the same pairs matched here without it (one worker's run).
    out["overhead_vs_serial_1"] = out["matching_seconds_1"] / out["serial_seconds"] - 1
    print(f"serial (no Dask) {out['serial_seconds']:.2f} s; speed-up 2 vs 1 workers "
          f"{out['speedup']:.2f}x", flush=True)  # fmt: skip
    return out


def table(rows: list[dict]) -> Table:
    by = {r["part"]: r for r in rows}
    t = Table("CMU hotel, 101 frames, into a COLMAP database", ["measure", "globalmatch", "peer"])
    if "hotel" in by:
        h = by["hotel"]
        p = by.get("peer", {})
        t.add("hotel: registered images",
              f"{h['registered']} / {h['n_images']} ({100 * h['registered_fraction']:.0f} %)",
              p.get("registered"))  # fmt: skip
        t.add("hotel: 3D points", h["points3D"], p.get("points3D"))
        t.add("hotel: mean reprojection error (px)", h["mean_reprojection_error"],
              p.get("mean_reprojection_error"))  # fmt: skip
        t.add(f"hotel: inlier matches ({h['n_pairs']} pairs)", h["n_inliers"], p.get("n_inliers"))
        t.add("hotel: matching s", h["seconds_match_collection"], p.get("seconds_match"))
        t.add("hotel: mapper s", h["seconds_reconstruct"], p.get("seconds_reconstruct"))
        if p:
            t.notes.append(
                f"peer: {p['peer']}, its own SIFT matching and verification, same mapper"
            )
            if p["registered"] > h["registered"] or p["points3D"] > h["points3D"]:
                t.notes.append("COLMAP's matcher reconstructs more here (images or points)")
            if p["seconds_match"] < h["seconds_match_collection"]:
                t.notes.append(
                    f"COLMAP's matcher is faster: {p['seconds_match']:.1f} s against "
                    f"{h['seconds_match_collection']:.1f} s"
                )
    if "scaling" in by:
        s = by["scaling"]
        t.add("500 pairs, matching phase, 1 worker (s)", s["matching_seconds_1"],
              f"in-process, no Dask: {s['serial_seconds']:.2f}")  # fmt: skip
        t.add("500 pairs, matching phase, 2 workers (s)", s["matching_seconds_2"], None)
        t.add("speed-up 2 vs 1 workers", s["speedup"], None)
        t.add("scheduler overhead, 2 workers", f"{100 * s['overhead_2']:.1f} %", None)
        t.add("Dask, 1 worker, against no Dask", f"{100 * s['overhead_vs_serial_1']:+.1f} %", None)
    return t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="hotel,peer,scaling", help="parts, comma-separated")
    parser.add_argument("--workers", type=int, default=None, help="hotel part (default: cores)")
    parser.add_argument("--work", default=None, help="keep the databases here (default: temp)")
    parser.add_argument("--out", type=Path, default=None, help="results file")
    args = parser.parse_args()
    parts = [p.strip() for p in args.only.split(",") if p.strip()]
    env = harness.env_info(peers.PACKAGES["collection"])
    work_ctx = tempfile.TemporaryDirectory() if args.work is None else None
    work = Path(args.work) if args.work else Path(work_ctx.name)  # type: ignore[union-attr]
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    for part in parts:
        if part == "hotel":
            rows.append(part_hotel(work, args.workers))
        elif part == "peer":
            rows.append(part_peer(work))
        elif part == "scaling":
            rows.append(part_scaling(work))
        else:
            sys.exit(f"unknown part {part!r}")
    result = table(rows)
    harness.print_table(result)
    path = harness.write_results(SCRIPT, env, [result], out=args.out)
    print(f"\nresults: {path}")
    if work_ctx is not None:
        work_ctx.cleanup()


if __name__ == "__main__":
    main()
