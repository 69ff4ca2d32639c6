"""Image collections on Dask into a COLMAP database: CMU hotel, scaling, COLMAP's matcher.

Three parts (``--only hotel,peer,scaling`` to pick; all by default):

- ``hotel``: the 101 CMU hotel frames, ``match_collection(pairs="sequential:5")`` on the
  default local cluster (one worker process per core), then ``reconstruct`` (pycolmap's
  incremental mapper with globalmatch's defaults): registered fraction, mean reprojection
  error, 3D points, times. Bars: at least 95 % registered, error under 1 px.
- ``peer``: COLMAP's own matcher on the same features: the hotel database's cameras, images,
  keypoints and descriptors copied, its matches and two-view geometries cleared, then
  ``pycolmap.match_sequential`` (overlap 5, no quadratic overlap: the same 490 pairs) with
  COLMAP's default SIFT matching and geometric verification, and the same mapper options.
  Bar: our database reconstructs at least as many images, with at least as many points.
- ``scaling``: 500 hotel pairs (sequential:5, plus the 10 first pairs six frames apart) on
  cached features, matched with 1 and then 2 local worker processes (fresh databases):
  the matching phase's wall time, the speed-up (bar: >= 1.7x on 2 cores), and the scheduler
  overhead of the 2-worker run (bar: under 5 %): ``1 - (time inside the matching tasks) /
  (wall time x workers)``, with the same 500 pairs matched in this process without Dask as
  a second measure (one BLAS thread, as in a worker).

Results go to ``benchmarks/results/collection.json`` and a markdown table on stdout. Data
from ``$GLOBALMATCH_DATA`` (or ``../shared/data`` beside the checkout). Re-run on a quiet
machine with::

    nice python benchmarks/bench_collection.py            # ~6 min on 2 cores
    nice python benchmarks/bench_collection.py --only scaling
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
RESULTS = ROOT / "results"


def data_dir() -> Path:
    env = os.environ.get("GLOBALMATCH_DATA")
    path = Path(env) if env else ROOT.parents[1] / "shared" / "data"
    if not (path / "cmu_hotel" / "images").is_dir():
        sys.exit(f"no CMU hotel frames under {path} (set GLOBALMATCH_DATA)")
    return path


def hotel_frames() -> list[str]:
    root = data_dir() / "cmu_hotel" / "images"
    return [str(root / f"hotel.seq{k}.png") for k in range(101)]


def part_hotel(work: Path, n_workers: int | None) -> dict:
    from globalmatch.collection import match_collection, reconstruct

    db = work / "hotel.db"
    tic = time.perf_counter()
    s = match_collection(
        hotel_frames(), database=db, pairs="sequential:5", n_workers=n_workers,
        cache_dir=work / "cache",
    )  # fmt: skip
    t_match = time.perf_counter() - tic
    print(s.report(), flush=True)
    shutil.copy(db, work / "hotel_mapped.db")
    tic = time.perf_counter()
    rec = reconstruct(work / "hotel_mapped.db", s.image_root, RESULTS / "collection_hotel_model")
    t_rec = time.perf_counter() - tic
    print(rec.report(), flush=True)
    return {
        "part": "hotel",
        "n_images": len(s.names),
        "n_pairs": len(s.pairs),
        "n_done": s.n_done,
        "n_failed": s.n_failed,
        "n_inliers": s.n_inliers,
        "n_workers": s.n_workers,
        "seconds_match_collection": t_match,
        "seconds": s.seconds,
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
        "picture": str(rec.picture),
        "bar_registered_95": rec.registered_fraction >= 0.95,
        "bar_error_below_1px": rec.mean_reprojection_error < 1.0,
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
    tic = time.perf_counter()
    pycolmap.match_sequential(str(db_path), pairing_options=pairing, device=pycolmap.Device.cpu)
    t_match = time.perf_counter() - tic
    db = pycolmap.Database.open(str(db_path))
    n_pairs = int(db.num_matched_image_pairs())
    n_inliers = int(db.num_inlier_matches())
    db.close()
    tic = time.perf_counter()
    rec = reconstruct(db_path, data_dir() / "cmu_hotel" / "images", work / "colmap_model")
    t_rec = time.perf_counter() - tic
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
    from globalmatch.collection._features import extract_features, match_chunk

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
        out[f"matching_seconds_{n}"] = s.seconds["matching"]
        out[f"task_seconds_{n}"] = s.seconds["task"]
        out[f"overhead_{n}"] = s.scheduler_overhead
        print(f"{n} worker(s): matching {s.seconds['matching']:.2f} s, inside tasks "
              f"{s.seconds['task']:.2f} s, overhead {100 * s.scheduler_overhead:.1f} %",
              flush=True)  # fmt: skip
    jobs = [(i, j, recs[i]["cache"], recs[j]["cache"]) for i, j in pairs.tolist()]
    # One BLAS thread, as in a Dask worker (its nanny sets OMP_NUM_THREADS=1 and the like).
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        tic = time.perf_counter()
        match_chunk(jobs, {})
        out["serial_seconds"] = time.perf_counter() - tic
    out["speedup"] = out["matching_seconds_1"] / out["matching_seconds_2"]
    # Dask's overhead against the same pairs matched here without it (one worker's run).
    out["overhead_vs_serial_1"] = out["matching_seconds_1"] / out["serial_seconds"] - 1
    out["bar_speedup_1_7"] = out["speedup"] >= 1.7
    out["bar_overhead_5pct"] = out["overhead_2"] < 0.05
    print(f"serial (no Dask) {out['serial_seconds']:.2f} s; speed-up 2 vs 1 workers "
          f"{out['speedup']:.2f}x", flush=True)  # fmt: skip
    return out


def table(rows: list[dict]) -> str:
    by = {r["part"]: r for r in rows}
    lines = ["| measure | globalmatch | peer / bar |", "|---|---|---|"]
    if "hotel" in by:
        h = by["hotel"]
        p = by.get("peer", {})
        lines += [
            f"| hotel: registered images | {h['registered']} / {h['n_images']} "
            f"({100 * h['registered_fraction']:.0f} %) | COLMAP: {p.get('registered', '-')}; "
            "bar >= 95 % |",
            f"| hotel: 3D points | {h['points3D']} | COLMAP: {p.get('points3D', '-')} |",
            f"| hotel: mean reprojection error (px) | {h['mean_reprojection_error']:.3f} | "
            f"COLMAP: {p.get('mean_reprojection_error', float('nan')):.3f}; bar < 1 |",
            f"| hotel: inlier matches ({h['n_pairs']} pairs) | {h['n_inliers']} | "
            f"COLMAP: {p.get('n_inliers', '-')} |",
            f"| hotel: match_collection / mapper (s) | {h['seconds_match_collection']:.1f} / "
            f"{h['seconds_reconstruct']:.1f} | COLMAP matcher: "
            f"{p.get('seconds_match', float('nan')):.1f} |",
        ]
    if "scaling" in by:
        s = by["scaling"]
        lines += [
            f"| 500 pairs, matching phase, 1 / 2 workers (s) | {s['matching_seconds_1']:.2f} / "
            f"{s['matching_seconds_2']:.2f} | in-process, no Dask: {s['serial_seconds']:.2f} |",
            f"| speed-up 2 vs 1 workers | {s['speedup']:.2f}x | bar >= 1.7x |",
            f"| scheduler overhead, 2 workers | {100 * s['overhead_2']:.1f} % | bar < 5 % |",
            f"| Dask, 1 worker, against no Dask | {100 * s['overhead_vs_serial_1']:+.1f} % | |",
        ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="hotel,peer,scaling", help="parts, comma-separated")
    parser.add_argument("--workers", type=int, default=None, help="hotel part (default: cores)")
    parser.add_argument("--work", default=None, help="keep the databases here (default: temp)")
    parser.add_argument("--out", default=str(RESULTS / "collection.json"))
    args = parser.parse_args()
    parts = [p.strip() for p in args.only.split(",") if p.strip()]
    RESULTS.mkdir(exist_ok=True)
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
    meta = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.platform()}",
        "python": platform.python_version(),
        "load_average_at_end": os.getloadavg(),
    }
    with open(args.out, "w") as fh:
        json.dump({"meta": meta, "rows": rows}, fh, indent=2, default=str)
    print()
    print(table(rows))
    print(f"\n{meta['machine']}; load average at the end {meta['load_average_at_end']}")
    if work_ctx is not None:
        work_ctx.cleanup()


if __name__ == "__main__":
    main()
