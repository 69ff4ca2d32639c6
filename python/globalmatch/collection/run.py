"""``match_collection``: features and pair matching on Dask, one writer, a summary."""

from __future__ import annotations

import logging
import math
import os
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from globalmatch import _validation as _v
from globalmatch.collection.database import ColmapWriter, write_matches_file
from globalmatch.collection.features import extract_features, load_features, match_chunk
from globalmatch.collection.pairs import parse_pairs, select_pairs

__all__ = ["CollectionSummary", "PairFailure", "match_collection", "open_client"]

# match_images' option names -> guided_match's.
_MATCHER_OPTIONS = {
    "model": "model",
    "knn": "knn",
    "ratio": "ratio",
    "guided_ratio": "guided_ratio",
    "radius": "radius",
    "band": "band",
    "geometry_threshold": "threshold",
    "min_inliers": "min_inliers",
    "max_rounds": "max_rounds",
    "k": "k",
}


@dataclass(frozen=True)
class PairFailure:
    """A pair (or an image) that was not matched, and why."""

    pair: tuple[int, int] | None
    image: int | None
    reason: str


@dataclass(frozen=True, repr=False)
class CollectionSummary:
    """What :func:`match_collection` did.

    Attributes
    ----------
    names : tuple of str
        The image names in the database, in the order given.
    image_ids : tuple of int or None
        Their COLMAP image ids (None: the image could not be read).
    pairs : (P, 2) int64
        Every selected pair (image indices).
    n_done : int
        Pairs matched and written by this run.
    n_skipped : int
        Pairs not matched: already in the database (``n_already``) or with an image that
        could not be read.
    n_already : int
        Pairs found finished in the database (an earlier run): not matched again.
    failed : tuple of PairFailure
        Pairs whose matching raised, and unreadable images, with the reasons. Failed pairs
        are not written, so the next run tries them again.
    skipped : tuple of PairFailure
        The pairs skipped because of an image, with the reason.
    few_features : tuple of int
        Images with fewer than ``min_inliers`` features (kept, with their few or zero
        matches).
    n_matches, n_inliers : int
        Matches and geometric inliers written by this run.
    n_dropped : int
        Inlier matches dropped by the track check (``consistent_tracks``): they would have
        put two keypoints of one image into one track.
    tracks_checked : bool
        The track check ran (every selected pair finished).
    n_workers : int
        Dask workers that ran the tasks.
    seconds : dict
        Wall seconds of ``setup`` (the cluster), ``features``, ``database`` (images and
        keypoints), ``matching`` (submitting the first chunk to writing the last) and
        ``total``; ``task`` is the time spent inside the matching tasks, summed over tasks.
    database : str
        The COLMAP database.
    matches_file : str or None
        The npz matches file, when asked for.
    image_root : str
        The folder the names are relative to (COLMAP's ``image_path``).
    """

    names: tuple[str, ...]
    image_ids: tuple[int | None, ...]
    pairs: NDArray[np.int64]
    n_done: int
    n_skipped: int
    n_already: int
    failed: tuple[PairFailure, ...]
    skipped: tuple[PairFailure, ...]
    few_features: tuple[int, ...]
    n_matches: int
    n_inliers: int
    n_workers: int
    n_dropped: int = 0
    tracks_checked: bool = False
    seconds: dict[str, float] = field(default_factory=dict)
    database: str = ""
    matches_file: str | None = None
    image_root: str = ""

    @property
    def n_failed(self) -> int:
        """Pairs whose matching failed."""
        return sum(1 for f in self.failed if f.pair is not None)

    @property
    def scheduler_overhead(self) -> float:
        """Share of the workers' matching time not spent inside a matching task
        (``1 - task / (matching * n_workers)``): scheduling, transfers, the writer, idle
        workers at the end."""
        wall = self.seconds.get("matching", 0.0) * max(self.n_workers, 1)
        return (
            0.0
            if wall <= 0 or self.n_done == 0
            else max(0.0, 1.0 - self.seconds.get("task", 0.0) / wall)
        )

    def report(self) -> str:
        """The summary in a few lines of text."""
        lines = [
            f"{len(self.names)} images, {len(self.pairs)} pairs: {self.n_done} matched, "
            f"{self.n_skipped} skipped ({self.n_already} already in the database), "
            f"{self.n_failed} failed; {self.n_inliers} inlier matches written"
        ]
        if self.tracks_checked:
            lines.append(
                f"  tracks checked: {self.n_dropped} inlier matches dropped that joined two "
                "keypoints of one image"
            )
        for f in self.failed:
            what = f"image {self.names[f.image]}" if f.image is not None else f"pair {f.pair}"
            lines.append(f"  failed: {what}: {f.reason}")
        if self.skipped:
            lines.append(f"  skipped {len(self.skipped)} pairs of unreadable images")
        if self.few_features:
            few = ", ".join(self.names[i] for i in self.few_features)
            lines.append(f"  few features (kept, with their matches): {few}")
        s = self.seconds
        lines.append(
            f"  {self.n_workers} workers; {s.get('total', 0.0):.1f} s (features "
            f"{s.get('features', 0.0):.1f} s, matching {s.get('matching', 0.0):.1f} s, "
            f"scheduler overhead {100 * self.scheduler_overhead:.1f} %)"
        )
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"CollectionSummary(images={len(self.names)}, pairs={len(self.pairs)}, "
            f"done={self.n_done}, skipped={self.n_skipped}, failed={self.n_failed})"
        )


def open_client(
    client: Any = None, scheduler: str | None = None, n_workers: int | None = None
) -> tuple[Any, Any]:
    """``(client, cluster)``: the given client; a client of the scheduler at ``scheduler``
    (an address such as ``tcp://host:8786`` or a scheduler file); or a new ``LocalCluster``
    of ``n_workers`` single-threaded worker processes (default: one per core). The caller
    closes a client made here, and ``cluster`` (None unless made here)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:
        raise ImportError(
            f"match_collection runs on Dask ({exc}); install the extra: "
            'pip install "globalmatch[distributed]"'
        ) from None
    if client is not None:
        if scheduler is not None:
            raise ValueError("give either `client` or `scheduler`, not both")
        return client, None
    if scheduler is not None:
        if os.path.isfile(scheduler):
            return Client(scheduler_file=scheduler), None
        if "://" not in scheduler and ":" not in scheduler:
            raise ValueError(
                f"`scheduler` must be an address (tcp://host:8786) or a scheduler file, got "
                f"{scheduler!r}"
            )
        return Client(scheduler, timeout="20s"), None
    import dask

    n = _v.check_int(n_workers, "n_workers", 1) if n_workers is not None else os.cpu_count() or 1
    # Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which turns off glibc's
    # adaptive mmap threshold: every temporary array of the matcher is then mapped and
    # unmapped afresh, and matching runs 1.7-1.9x slower (60 hotel pairs: 2.8 s against
    # 4.6-5.4 s). The workers keep glibc's default here; OMP_NUM_THREADS=1 and the like stay.
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        )
    return Client(cluster), cluster


def _names(images: Sequence[Any]) -> tuple[list[Any], list[str], str]:
    """The task sources, the image names (relative to their common folder) and that folder."""
    paths = [os.path.abspath(os.fspath(p)) for p in images if not isinstance(p, tuple)]
    root = os.path.commonpath([os.path.dirname(p) for p in paths]) if paths else ""
    sources: list[Any] = []
    names: list[str] = []
    for t, img in enumerate(images):
        if isinstance(img, tuple):
            if len(img) != 2 or not isinstance(img[0], str) or not isinstance(img[1], bytes):
                raise TypeError(f"`images[{t}]` must be a path or a (name, bytes) pair")
            sources.append(img)
            names.append(img[0])
        elif isinstance(img, (str, os.PathLike)):
            p = os.path.abspath(os.fspath(img))
            sources.append(p)
            names.append(os.path.relpath(p, root).replace(os.sep, "/"))
        else:
            raise TypeError(
                f"`images[{t}]` must be a path or a (name, bytes) pair, got {type(img).__name__}"
            )
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ValueError(f"`images` names {dup!r} twice")
    return sources, names, root


def _matcher_options(options: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(options) - set(_MATCHER_OPTIONS))
    if unknown:
        raise TypeError(
            f"match_collection got unknown matcher options {unknown}; the matcher takes "
            f"{sorted(_MATCHER_OPTIONS)} (those of match_images' descriptor path)"
        )
    out = {_MATCHER_OPTIONS[k]: v for k, v in options.items()}
    if out.get("k") == "auto":
        out["k"] = None
    return out


def match_collection(
    images: Sequence[Any],
    *,
    database: str | os.PathLike[str],
    pairs: Any = "sequential:10",
    client: Any = None,
    scheduler: str | None = None,
    n_workers: int | None = None,
    matches_file: str | os.PathLike[str] | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    send_bytes: bool = False,
    chunk_size: int | None = None,
    descriptor: str = "sift",
    n_points: int = 2000,
    camera_model: str = "SIMPLE_PINHOLE",
    progress: bool = False,
    consistent_tracks: bool = True,
    callback: Callable[[tuple[int, int], dict[str, Any]], None] | None = None,
    **matcher_options: Any,
) -> CollectionSummary:
    r"""Match the chosen pairs of an image collection on Dask, into a COLMAP database.

    1. **Features**: OpenCV SIFT (or ORB) keypoints and descriptors of every image, as in
       :func:`globalmatch.images.two_view.match_images`' descriptor path (``n_points`` per
       image), one Dask task per image, cached in ``cache_dir`` under a hash of the image's
       bytes and the options (a second run reads them back).
    2. **Pairs** (:func:`select_pairs`): ``"sequential:W"``, ``"exhaustive"``,
       ``"retrieval:K"`` (bag of visual words on the descriptors) or a list of ``(i, j)``.
    3. **Matching**: pairs grouped into tasks of ``chunk_size``; in each, every pair is
       matched by :func:`globalmatch.images.guided.guided_match` (the symmetric ratio
       tentative matching, MAGSAC++ geometry, guided global re-matching; ``matcher_options``
       are ``match_images``' names: ``model``, ``knn``, ``ratio``, ``guided_ratio``,
       ``radius``, ``band``, ``geometry_threshold``, ``min_inliers``, ``max_rounds``, ``k``).
       ``model`` defaults to ``"fundamental"`` here (``match_images``: ``"auto"``): the
       guided support of a homography keeps only matches within ``radius`` of its transfer,
       which drops the off-plane matches that structure from motion needs (CMU hotel,
       sequential:5, before the track check of step 5: 2365 3D points and 0.35 px with
       ``"fundamental"``, 2119 and 0.41 px with ``"auto"``, which chose homographies for
       neighbouring frames).
    4. **Writing**: this process alone writes to ``database`` (``pycolmap.Database``):
       cameras, images, keypoints, descriptors, then each chunk's matches and two-view
       geometries (``F``: ``UNCALIBRATED``, ``H``: ``PLANAR_OR_PANORAMIC``, with the inlier
       matches; no geometry: ``UNDEFINED``, no match) in one transaction as soon as the chunk
       finishes. ``pycolmap.incremental_mapping`` reconstructs from it directly
       (:func:`reconstruct`).
    5. **Tracks** (``consistent_tracks``): the inlier matches of all the pairs form tracks;
       a track with two keypoints of one image holds a wrong match that no two-view test
       can see (to the wrong one of two similar points along the epipolar line). Once
       every selected pair is finished, the links are taken from the most similar
       descriptors to the least and a link is dropped when it would join two tracks that
       share an image (Kruskal's rule on a union-find, in Rust). On CMU hotel
       (sequential:5) it drops 1.1 % of the inlier matches and the conflicting tracks go
       from 536 to 0. A second run drops nothing more.

    Parameters
    ----------
    images : sequence of path or (name, bytes)
        The images, in order. Paths are read by the workers (they must all see them) unless
        ``send_bytes``; ``(name, bytes)`` pairs are sent to the workers.
    database : path
        The COLMAP database, created if absent. An existing one resumes: its finished pairs
        are not matched again.
    pairs : str or (P, 2) array_like of int, default "sequential:10"
        The pairs to match (see :func:`select_pairs`).
    client : distributed.Client, optional
        A Dask client to run on. Default: ``scheduler`` if given, else a ``LocalCluster``
        of ``n_workers`` single-threaded processes (one per core), closed at the end.
    scheduler : str, optional
        Address (``tcp://host:8786``) or scheduler file of a cluster started with
        ``dask scheduler`` / ``dask worker``.
    n_workers : int, optional
        Workers of the local cluster.
    matches_file : path, optional
        Also write the selected pairs' matches to this npz file (:func:`read_matches_file`).
    cache_dir : path, optional
        The feature cache (default: ``<database>.features``); the workers must see it.
    send_bytes : bool, default False
        Read the images here and send their bytes to the workers.
    chunk_size : int, optional
        Pairs per task; default ``min(200, ceil(P / (4 n_workers)))``.
    descriptor : {"sift", "orb"}, default "sift"
    n_points : int, default 2000
        Features per image.
    camera_model : str, default "SIMPLE_PINHOLE"
        COLMAP camera model. Images with an EXIF focal length get it as a prior (one camera
        per size and focal length); the others share one camera per image size, with
        COLMAP's default focal length guess (1.2 times the larger side) left to the mapper.
        A pinhole by default: the distortion term of COLMAP's ``SIMPLE_RADIAL`` is ill-posed
        on narrow-field sequences (on CMU hotel it ran to 20, and the mapper rejected the
        camera as bogus after two images).
    progress : bool, default False
        A progress bar over the pairs (tqdm, on stderr).
    consistent_tracks : bool, default True
        Once every selected pair is finished (none failed, none left), drop the inlier
        matches that would put two keypoints of one image into one track (step 5).
    callback : callable, optional
        Called as ``callback((i, j), record)`` after each pair is written.
    **matcher_options
        Passed to the pair matcher (see step 3).

    Returns
    -------
    CollectionSummary
        Pairs done, skipped and failed with the reasons, images with few features, times.

    Raises
    ------
    ValueError, TypeError
        Bad arguments (an unknown matcher option is a TypeError naming it).
    KeyboardInterrupt
        Re-raised after the pending tasks are cancelled and the database is closed: every
        chunk written so far is kept, and the next run resumes from it.

    Notes
    -----
    A worker that dies mid-task loses nothing: Dask runs its tasks again elsewhere, and a
    chunk that reaches the writer twice is written once. An unreadable image is reported and
    its pairs skipped; an image with too few features is kept, its pairs written with zero
    matches.
    """
    t_start = time.perf_counter()
    if descriptor not in ("sift", "orb"):
        raise ValueError(f"`descriptor` must be 'sift' or 'orb', got {descriptor!r}")
    n_points = _v.check_int(n_points, "n_points", 1)
    send_bytes = _v.check_bool(send_bytes, "send_bytes")
    progress = _v.check_bool(progress, "progress")
    consistent_tracks = _v.check_bool(consistent_tracks, "consistent_tracks")
    if chunk_size is not None:
        chunk_size = _v.check_int(chunk_size, "chunk_size", 1)
    options = {"model": "fundamental", **_matcher_options(matcher_options)}
    sources, names, root = _names(list(images))
    n = len(sources)
    # Bad specifications fail before any work; the descriptors are kept only for retrieval.
    retrieval = parse_pairs(pairs, n)[0] == "retrieval"
    db_path = os.fspath(database)
    cache = os.fspath(cache_dir) if cache_dir is not None else db_path + ".features"
    os.makedirs(cache, exist_ok=True)
    if send_bytes:
        tasks_src = [s if isinstance(s, tuple) else _read_or_path(s) for s in sources]
    else:
        tasks_src = sources
    writer = ColmapWriter(db_path, camera_model=camera_model)
    run = uuid.uuid4().hex[:8]
    seconds: dict[str, float] = {}
    cl, cluster = None, None
    futures: list[Any] = []
    try:
        tic = time.perf_counter()
        cl, cluster = open_client(client, scheduler, n_workers)
        n_workers_used = max(1, len(cl.scheduler_info(n_workers=-1)["workers"]))
        seconds["setup"] = time.perf_counter() - tic

        # 1. Features, one task per image.
        tic = time.perf_counter()
        futures = [
            cl.submit(
                extract_features, t, src, cache, descriptor, n_points, key=f"gm-features-{run}-{t}"
            )
            for t, src in enumerate(tasks_src)
        ]
        records = cl.gather(futures)
        futures = []
        seconds["features"] = time.perf_counter() - tic

        # 2. Images into the database, in order.
        tic = time.perf_counter()
        failed: list[PairFailure] = []
        image_ids: list[int | None] = [None] * n
        descs: list[Any] = [np.empty((0, 128), np.float32)] * n
        few = []
        min_feat = int(options.get("min_inliers", 12))
        for t, rec in enumerate(records):
            if not rec["ok"]:
                failed.append(PairFailure(None, t, rec["error"]))
                continue
            feats = load_features(rec["cache"])
            image_ids[t] = writer.add_image(names[t], rec, feats)
            if retrieval:
                descs[t] = feats["descriptors"]
            if len(feats["points"]) < min_feat:
                few.append(t)
        seconds["database"] = time.perf_counter() - tic

        # 3. Pairs, minus the finished ones.
        selected = select_pairs(n, pairs, descriptors=descs if retrieval else None)
        todo, skipped = [], []
        n_already = 0
        for i, j in selected.tolist():
            a, b = image_ids[i], image_ids[j]
            if a is None or b is None:
                bad = i if a is None else j
                skipped.append(PairFailure((i, j), bad, f"image {names[bad]} could not be read"))
            elif writer.is_done(a, b):
                n_already += 1
            else:
                todo.append((i, j))

        # 4. Matching, written as the chunks finish.
        tic = time.perf_counter()
        size = chunk_size or max(1, min(200, math.ceil(len(todo) / (4 * n_workers_used))))
        chunks = [todo[s : s + size] for s in range(0, len(todo), size)]
        futures = [
            cl.submit(
                match_chunk,
                [(i, j, records[i]["cache"], records[j]["cache"]) for i, j in ch],
                options,
                key=f"gm-match-{run}-{c}",
            )
            for c, ch in enumerate(chunks)
        ]
        chunk_of = {f.key: ch for f, ch in zip(futures, chunks)}
        n_done = n_matches = n_inliers = 0
        task_seconds = 0.0
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(todo), desc="pairs", unit="pair")
        try:
            from distributed import as_completed

            seen: set[str] = set()
            for fut in as_completed(futures):
                if fut.key in seen:  # pragma: no cover - as_completed yields each once
                    continue
                seen.add(fut.key)
                try:
                    out = fut.result()
                except Exception as exc:  # the task itself failed (a worker killed too often)
                    reason = f"task failed: {type(exc).__name__}: {exc}"
                    failed.extend(PairFailure(p, None, reason) for p in chunk_of[fut.key])
                    if bar is not None:
                        bar.update(len(chunk_of[fut.key]))
                    continue
                task_seconds += out["seconds"]
                batch = []
                for rec in out["results"]:
                    i, j = rec["pair"]
                    if rec["status"] != "ok":
                        failed.append(PairFailure((i, j), None, rec["message"]))
                        continue
                    a, b = image_ids[i], image_ids[j]
                    assert a is not None and b is not None
                    batch.append((a, b, rec))
                writer.write_chunk(batch)
                for _, _, rec in batch:
                    n_done += 1
                    n_matches += len(rec["matches"])
                    n_inliers += len(rec["inliers"])
                    if callback is not None:
                        callback(rec["pair"], rec)
                if bar is not None:
                    bar.update(len(out["results"]))
                fut.release()
        finally:
            if bar is not None:
                bar.close()
        futures = []
        seconds["matching"] = time.perf_counter() - tic
        seconds["task"] = task_seconds
        n_dropped, checked = 0, False
        if (
            consistent_tracks
            and n_done == len(todo)
            and not any(f.pair is not None for f in failed)
        ):
            tic = time.perf_counter()
            finished = []
            for i, j in selected.tolist():
                a, b = image_ids[i], image_ids[j]
                if a is not None and b is not None:
                    finished.append((a, b))
            n_dropped = writer.make_tracks_consistent(finished)
            checked = True
            seconds["tracks"] = time.perf_counter() - tic
        mf = None
        if matches_file is not None:
            mf = os.fspath(matches_file)
            write_matches_file(mf, writer, names, image_ids, selected)
    finally:
        if futures and cl is not None:
            cl.cancel(futures)
        writer.close()
        if cl is not None and cl is not client:  # a client made here, for a scheduler or
            cl.close()  # a local cluster
        if cluster is not None:
            cluster.close()
    seconds["total"] = time.perf_counter() - t_start
    return CollectionSummary(
        names=tuple(names),
        image_ids=tuple(image_ids),
        pairs=selected,
        n_done=n_done,
        n_skipped=len(skipped) + n_already,
        n_already=n_already,
        failed=tuple(failed),
        skipped=tuple(skipped),
        few_features=tuple(few),
        n_dropped=n_dropped,
        tracks_checked=checked,
        n_matches=n_matches,
        n_inliers=n_inliers,
        n_workers=n_workers_used,
        seconds=seconds,
        database=db_path,
        matches_file=mf,
        image_root=root,
    )


def _read_or_path(path: str) -> Any:
    """``(path, bytes)`` of a readable file; the path itself otherwise (the task reports
    it)."""
    try:
        with open(path, "rb") as fh:
            return (path, fh.read())
    except OSError:
        return path
