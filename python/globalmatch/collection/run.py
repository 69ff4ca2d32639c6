"""``match_collection``: features and pair matching on Dask, one writer, a summary."""

from __future__ import annotations

import json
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
from globalmatch.collection.pairs import parse_pairs, selected_pairs
from globalmatch.collection.tasks import extract_features, load_features, match_chunk
from globalmatch.solvers.outcome import Status, Succeeds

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
class CollectionSummary(Succeeds):
    """What :func:`match_collection` did.

    Attributes
    ----------
    status : Status
        ``"completed"``: every selected pair is finished in the database (matched by this
        run or an earlier one); ``"interrupted"``: Ctrl-C stopped the run (the chunks
        written so far are kept; the next run resumes from them); ``"not_run"``: some
        selected pairs were not matched (their matching failed, or one of their images could
        not be read: see ``failed`` and ``skipped``); the next run tries them again.
    success : bool
        ``status == "completed"`` (a property).
    message : str
        One line describing the outcome.
    names : tuple of str
        The image names in the database, in the order given.
    image_ids : tuple of int or None
        Their COLMAP image ids (None: the image could not be read, or the run was
        interrupted before it was written).
    image_pairs : (P, 2) int64
        Every selected pair of images (image indices); empty when the run was interrupted
        before the pairs were selected.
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
    n_workers : int
        Dask workers that ran the tasks.
    n_dropped : int
        Inlier matches dropped by the track check (``consistent_tracks``): they would have
        put two keypoints of one image into one track.
    tracks_checked : bool
        The track check ran (every selected pair finished).
    time : float
        Wall seconds of the whole call.
    stage_times : dict
        Wall seconds of the stages that ran: ``setup`` (the cluster), ``features``,
        ``database`` (images and keypoints), ``matching`` (submitting the first chunk to
        writing the last), ``tracks`` (the track check) and ``total`` (``time``).
    task_time : float
        Seconds spent inside the matching tasks, summed over tasks.
    database : str
        The COLMAP database.
    matches_file : str or None
        The npz matches file, when asked for.
    image_root : str
        The folder the names are relative to (COLMAP's ``image_path``).
    """

    status: Status
    message: str
    names: tuple[str, ...]
    image_ids: tuple[int | None, ...]
    image_pairs: NDArray[np.int64]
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
    time: float = 0.0
    stage_times: dict[str, float] = field(default_factory=dict)
    task_time: float = 0.0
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
        (``1 - task_time / (matching * n_workers)``): scheduling, transfers, the writer,
        idle workers at the end."""
        wall = self.stage_times.get("matching", 0.0) * max(self.n_workers, 1)
        return 0.0 if wall <= 0 or self.n_done == 0 else max(0.0, 1.0 - self.task_time / wall)

    def report(self) -> str:
        """The summary in a few lines of text."""
        lines = [
            f"{self.status}: {len(self.names)} images, {len(self.image_pairs)} pairs: "
            f"{self.n_done} matched, {self.n_skipped} skipped ({self.n_already} already in "
            f"the database), {self.n_failed} failed; {self.n_inliers} inlier matches written"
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
        s = self.stage_times
        lines.append(
            f"  {self.n_workers} workers; {self.time:.1f} s (features "
            f"{s.get('features', 0.0):.1f} s, matching {s.get('matching', 0.0):.1f} s, "
            f"scheduler overhead {100 * self.scheduler_overhead:.1f} %)"
        )
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"CollectionSummary(status={self.status!r}, images={len(self.names)}, "
            f"pairs={len(self.image_pairs)}, done={self.n_done}, skipped={self.n_skipped}, "
            f"failed={self.n_failed})"
        )


def _scheduler_address(scheduler: str) -> str:
    """The address of a scheduler given as an address or a scheduler file."""
    if os.path.isfile(scheduler):
        try:
            with open(scheduler, encoding="utf-8") as fh:
                return str(json.load(fh).get("address", ""))
        except (OSError, ValueError, AttributeError):
            return ""  # Dask's own reader reports the file
    return scheduler


def open_client(
    client: Any = None,
    scheduler: str | None = None,
    n_workers: int | None = None,
    *,
    security: Any = None,
    dashboard: str | None = None,
) -> tuple[Any, Any]:
    """``(client, cluster)`` to run a collection on.

    - ``client``: used as given (``security`` and ``dashboard`` do not apply).
    - ``scheduler``: a client of the scheduler at that address (``tcp://host:8786``,
      ``tls://host:8786``) or in that scheduler file (``dask scheduler --scheduler-file``),
      with ``security`` (a ``distributed.Security``: the CA, client certificate and key of
      a TLS cluster; required for a ``tls://`` scheduler).
    - neither: a new ``LocalCluster`` of ``n_workers`` single-threaded worker processes
      (default: one per core). The scheduler, the nanny and the workers listen on
      127.0.0.1 only, as does the scheduler's HTTP server: on a free port, without the
      dashboard pages unless ``dashboard`` gives their address (e.g.
      ``"127.0.0.1:8787"``; the dashboard needs ``bokeh``). ``security`` (e.g.
      ``Security.temporary()``) encrypts the cluster's own connections with TLS.

    The caller closes a client made here, and ``cluster`` (None unless made here).
    """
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
        address = _scheduler_address(scheduler)
        if address.startswith("tls://") and security is None:
            raise ValueError(
                f"`scheduler` {address} speaks TLS: give `security` (a distributed.Security "
                "with the cluster's CA, certificate and key; --tls-ca-file, --tls-cert, "
                "--tls-key on the command line)"
            )
        if os.path.isfile(scheduler):
            return Client(scheduler_file=scheduler, security=security), None
        if "://" not in scheduler and ":" not in scheduler:
            raise ValueError(
                f"`scheduler` must be an address (tcp://host:8786) or a scheduler file, got "
                f"{scheduler!r}"
            )
        return Client(scheduler, timeout="20s", security=security), None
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
            host="127.0.0.1",
            dashboard_address=dashboard or "127.0.0.1:0",
            scheduler_kwargs={"dashboard": dashboard is not None},
            security=security,
            silence_logs=logging.ERROR,
        )
    return Client(cluster, security=security), cluster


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
    security: Any = None,
    dashboard: str | None = None,
    **matcher_options: Any,
) -> CollectionSummary:
    r"""Match the chosen pairs of an image collection on Dask, into a COLMAP database.

    1. **Features**: OpenCV SIFT (or ORB) keypoints and descriptors of every image, as in
       :func:`globalmatch.images.two_view.match_images`' descriptor path (``n_points`` per
       image), one Dask task per image, cached in ``cache_dir`` under a hash of the image's
       bytes and the options (a second run reads them back).
    2. **Pairs** (:func:`~globalmatch.collection.select_pairs`): ``"sequential:W"``, ``"exhaustive"``,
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
       (:func:`~globalmatch.collection.reconstruct`).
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
        The pairs to match (see :func:`~globalmatch.collection.select_pairs`).
    client : distributed.Client, optional
        A Dask client to run on. Default: ``scheduler`` if given, else a ``LocalCluster``
        of ``n_workers`` single-threaded processes (one per core), closed at the end, that
        listens on 127.0.0.1 only (:func:`open_client`).
    scheduler : str, optional
        Address (``tcp://host:8786``, ``tls://host:8786``) or scheduler file of a cluster
        started with ``dask scheduler`` / ``dask worker``.
    n_workers : int, optional
        Workers of the local cluster.
    security : distributed.Security, optional
        TLS for a shared cluster: the CA, client certificate and key that the ``scheduler``
        (a ``tls://`` address, or a scheduler file of one) expects, e.g.
        ``Security(tls_ca_file="ca.pem", tls_client_cert="cert.pem",
        tls_client_key="key.pem", require_encryption=True)``; required for a ``tls://``
        scheduler. With the local cluster (e.g. ``Security.temporary()``), its own
        connections are encrypted. Not used with ``client`` (a client carries its own).
    dashboard : str, optional
        Address of the local cluster's dashboard, e.g. ``"127.0.0.1:8787"`` (needs
        ``bokeh``). Default: no dashboard pages; the scheduler's HTTP server listens on a
        free port of 127.0.0.1.
    matches_file : path, optional
        Also write the selected pairs' matches to this npz file (:func:`~globalmatch.collection.read_matches_file`).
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
        ``status`` (``"completed"``, ``"interrupted"``, ``"not_run"``), pairs done, skipped
        and failed with the reasons, images with few features, times. Ctrl-C is an outcome,
        not an exception: the pending tasks are cancelled, the database is closed with every
        chunk written so far, and the summary says ``"interrupted"``; the next run resumes
        from it.

    Raises
    ------
    ValueError, TypeError
        Bad arguments (an unknown matcher option is a TypeError naming it; a ``tls://``
        scheduler without ``security`` is a ValueError).

    Notes
    -----
    A worker that dies mid-task loses nothing: Dask runs its tasks again elsewhere, and a
    chunk that reaches the writer twice is written once. An unreadable image is reported and
    its pairs skipped; an image with too few features is kept, its pairs written with zero
    matches.
    """
    t_start = time.perf_counter()
    job = _check_job(
        images, database=database, pairs=pairs, client=client, scheduler=scheduler,
        n_workers=n_workers, matches_file=matches_file, cache_dir=cache_dir,
        send_bytes=send_bytes, chunk_size=chunk_size, descriptor=descriptor, n_points=n_points,
        camera_model=camera_model, progress=progress, consistent_tracks=consistent_tracks,
        callback=callback, security=security, dashboard=dashboard,
        matcher_options=matcher_options,
    )  # fmt: skip
    os.makedirs(job.cache, exist_ok=True)
    state = _State(image_ids=[None] * len(job.names))
    writer = ColmapWriter(job.database, camera_model=job.camera_model)
    cl, cluster = None, None
    try:
        tic = time.perf_counter()
        cl, cluster = open_client(
            client, job.scheduler, job.n_workers, security=job.security, dashboard=job.dashboard
        )
        state.n_workers = max(1, len(cl.scheduler_info(n_workers=-1)["workers"]))
        state.stage_times["setup"] = time.perf_counter() - tic
        records = _features(cl, job, state)
        descriptors = _add_images(writer, records, job, state)
        todo = _pairs_to_match(writer, job, descriptors, state)
        _match_pairs(cl, writer, records, todo, job, state)
        _check_tracks(writer, todo, job, state)
        if job.matches_file is not None:
            write_matches_file(job.matches_file, writer, job.names, state.image_ids, state.selected)
    except KeyboardInterrupt:
        state.interrupted = True
    finally:
        if state.futures and cl is not None:
            cl.cancel(state.futures)
        writer.close()
        if cl is not None and cl is not client:  # a client made here, for a scheduler or
            cl.close()  # a local cluster
        if cluster is not None:
            cluster.close()
    return _summary(job, state, time.perf_counter() - t_start)


@dataclass(frozen=True)
class _Job:
    """The arguments of :func:`match_collection`, checked once."""

    sources: list[Any]  # what the feature tasks read: paths, or (name, bytes)
    names: list[str]
    root: str
    pairs: tuple[str, int | None, NDArray[np.int64] | None]  # parsed (parse_pairs)
    database: str
    cache: str
    matches_file: str | None
    scheduler: str | None
    n_workers: int | None
    chunk_size: int | None
    descriptor: str
    n_points: int
    camera_model: str
    progress: bool
    consistent_tracks: bool
    callback: Callable[[tuple[int, int], dict[str, Any]], None] | None
    security: Any
    dashboard: str | None
    options: dict[str, Any]
    run: str  # a tag that makes this run's Dask keys unique

    @property
    def retrieval(self) -> bool:
        """The pairs come from retrieval (the descriptors are kept for it)."""
        return self.pairs[0] == "retrieval"


def _check_job(
    images: Sequence[Any],
    *,
    database: Any,
    pairs: Any,
    client: Any,
    scheduler: Any,
    n_workers: Any,
    matches_file: Any,
    cache_dir: Any,
    send_bytes: Any,
    chunk_size: Any,
    descriptor: Any,
    n_points: Any,
    camera_model: Any,
    progress: Any,
    consistent_tracks: Any,
    callback: Any,
    security: Any,
    dashboard: Any,
    matcher_options: dict[str, Any],
) -> _Job:
    """The arguments checked (errors name the argument), as typed values. Bad pair
    specifications fail here, before any work."""
    if descriptor not in ("sift", "orb"):
        raise ValueError(f"`descriptor` must be 'sift' or 'orb', got {descriptor!r}")
    n_points = _v.check_int(n_points, "n_points", 1)
    send_bytes = _v.check_bool(send_bytes, "send_bytes")
    progress = _v.check_bool(progress, "progress")
    consistent_tracks = _v.check_bool(consistent_tracks, "consistent_tracks")
    if chunk_size is not None:
        chunk_size = _v.check_int(chunk_size, "chunk_size", 1)
    if n_workers is not None:
        n_workers = _v.check_int(n_workers, "n_workers", 1)
    if scheduler is not None and not isinstance(scheduler, (str, os.PathLike)):
        raise TypeError(
            f"`scheduler` must be an address or a scheduler file, got {type(scheduler).__name__}"
        )
    if client is not None and scheduler is not None:
        raise ValueError("give either `client` or `scheduler`, not both")
    if dashboard is not None and not isinstance(dashboard, str):
        raise TypeError(
            f"`dashboard` must be an address such as '127.0.0.1:8787' or None, got "
            f"{type(dashboard).__name__}"
        )
    if dashboard is not None and (client is not None or scheduler is not None):
        raise ValueError(
            "`dashboard` is the local cluster's; a cluster given as `client` or `scheduler` "
            "serves its own"
        )
    if callback is not None and not callable(callback):
        raise TypeError(f"`callback` must be callable or None, got {type(callback).__name__}")
    if security is not None and not _is_security(security):
        raise TypeError(
            f"`security` must be a distributed.Security or None, got {type(security).__name__}"
        )
    options = {"model": "fundamental", **_matcher_options(matcher_options)}
    sources, names, root = _names(list(images))
    spec = parse_pairs(pairs, len(sources))
    db_path = os.fspath(database)
    if send_bytes:
        sources = [s if isinstance(s, tuple) else _read_or_path(s) for s in sources]
    return _Job(
        sources=sources,
        names=names,
        root=root,
        pairs=spec,
        database=db_path,
        cache=os.fspath(cache_dir) if cache_dir is not None else db_path + ".features",
        matches_file=os.fspath(matches_file) if matches_file is not None else None,
        scheduler=os.fspath(scheduler) if scheduler is not None else None,
        n_workers=n_workers,
        chunk_size=chunk_size,
        descriptor=descriptor,
        n_points=n_points,
        camera_model=camera_model,
        progress=progress,
        consistent_tracks=consistent_tracks,
        callback=callback,
        security=security,
        dashboard=dashboard,
        options=options,
        run=uuid.uuid4().hex[:8],
    )


def _is_security(value: object) -> bool:
    try:
        from distributed import Security
    except ImportError:  # open_client says what to install
        return True
    return isinstance(value, Security)


@dataclass
class _State:
    """What the run has done so far (the summary is made of it, whole or interrupted)."""

    image_ids: list[int | None]
    selected: NDArray[np.int64] = field(default_factory=lambda: np.empty((0, 2), np.int64))
    failed: list[PairFailure] = field(default_factory=list)
    skipped: list[PairFailure] = field(default_factory=list)
    few: list[int] = field(default_factory=list)
    n_already: int = 0
    n_done: int = 0
    n_matches: int = 0
    n_inliers: int = 0
    n_dropped: int = 0
    tracks_checked: bool = False
    n_workers: int = 0
    task_time: float = 0.0
    stage_times: dict[str, float] = field(default_factory=dict)
    futures: list[Any] = field(default_factory=list)  # pending, cancelled on the way out
    interrupted: bool = False


def _features(cl: Any, job: _Job, state: _State) -> list[dict[str, Any]]:
    """Step 1: the features of every image, one task per image (cached)."""
    tic = time.perf_counter()
    state.futures = []
    for t, src in enumerate(job.sources):
        key = f"gm-features-{job.run}-{t}"
        args = (extract_features, t, src, job.cache, job.descriptor, job.n_points)
        state.futures.append(cl.submit(*args, key=key))
    records: list[dict[str, Any]] = cl.gather(state.futures)
    state.futures = []
    state.stage_times["features"] = time.perf_counter() - tic
    return records


def _add_images(
    writer: ColmapWriter, records: list[dict[str, Any]], job: _Job, state: _State
) -> list[Any] | None:
    """Step 2: the images into the database, in order; their descriptors for retrieval."""
    tic = time.perf_counter()
    descs: list[Any] = [np.empty((0, 128), np.float32)] * len(records)
    min_feat = int(job.options.get("min_inliers", 12))
    for t, rec in enumerate(records):
        if not rec["ok"]:
            state.failed.append(PairFailure(None, t, rec["error"]))
            continue
        feats = load_features(rec["cache"])
        state.image_ids[t] = writer.add_image(job.names[t], rec, feats)
        if job.retrieval:
            descs[t] = feats["descriptors"]
        if len(feats["points"]) < min_feat:
            state.few.append(t)
    state.stage_times["database"] = time.perf_counter() - tic
    return descs if job.retrieval else None


def _pairs_to_match(
    writer: ColmapWriter, job: _Job, descriptors: list[Any] | None, state: _State
) -> list[tuple[int, int]]:
    """Step 3: the selected pairs, less those finished in the database and those of an
    unreadable image."""
    state.selected = selected_pairs(len(job.names), job.pairs, descriptors)
    todo = []
    for i, j in state.selected.tolist():
        a, b = state.image_ids[i], state.image_ids[j]
        if a is None or b is None:
            bad = i if a is None else j
            reason = f"image {job.names[bad]} could not be read"
            state.skipped.append(PairFailure((i, j), bad, reason))
        elif writer.is_done(a, b):
            state.n_already += 1
        else:
            todo.append((i, j))
    return todo


def _match_pairs(
    cl: Any,
    writer: ColmapWriter,
    records: list[dict[str, Any]],
    todo: list[tuple[int, int]],
    job: _Job,
    state: _State,
) -> None:
    """Step 4: the pairs matched in chunks, each written as soon as it finishes."""
    from distributed import as_completed

    tic = time.perf_counter()
    size = job.chunk_size or max(1, min(200, math.ceil(len(todo) / (4 * state.n_workers))))
    chunks = [todo[s : s + size] for s in range(0, len(todo), size)]
    state.futures = [
        cl.submit(
            match_chunk,
            [(i, j, records[i]["cache"], records[j]["cache"]) for i, j in ch],
            job.options,
            key=f"gm-match-{job.run}-{c}",
        )
        for c, ch in enumerate(chunks)
    ]
    chunk_of = {f.key: ch for f, ch in zip(state.futures, chunks)}
    bar = None
    if job.progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc="pairs", unit="pair")
    try:
        seen: set[str] = set()
        for fut in as_completed(state.futures):
            if fut.key in seen:  # pragma: no cover - as_completed yields each once
                continue
            seen.add(fut.key)
            n = _write_chunk(writer, fut, chunk_of[fut.key], job, state)
            if bar is not None:
                bar.update(n)
            fut.release()
    finally:
        if bar is not None:
            bar.close()
        state.stage_times["matching"] = time.perf_counter() - tic
    state.futures = []


def _write_chunk(
    writer: ColmapWriter, fut: Any, chunk: list[tuple[int, int]], job: _Job, state: _State
) -> int:
    """Write a finished chunk's matched pairs (its failed ones are reported); returns the
    number of pairs the chunk held."""
    try:
        out = fut.result()
    except Exception as exc:  # the task itself failed (a worker killed too often)
        reason = f"task failed: {type(exc).__name__}: {exc}"
        state.failed.extend(PairFailure(p, None, reason) for p in chunk)
        return len(chunk)
    state.task_time += out["seconds"]
    batch = []
    for rec in out["results"]:
        i, j = rec["pair"]
        if rec["status"] != "ok":
            state.failed.append(PairFailure((i, j), None, rec["message"]))
            continue
        a, b = state.image_ids[i], state.image_ids[j]
        assert a is not None and b is not None
        batch.append((a, b, rec))
    writer.write_chunk(batch)
    for _, _, rec in batch:  # counted before the callbacks: one may raise (Ctrl-C)
        state.n_done += 1
        state.n_matches += len(rec["matches"])
        state.n_inliers += len(rec["inliers"])
    if job.callback is not None:
        for _, _, rec in batch:
            job.callback(rec["pair"], rec)
    return len(out["results"])


def _check_tracks(
    writer: ColmapWriter, todo: list[tuple[int, int]], job: _Job, state: _State
) -> None:
    """Step 5: once every selected pair is finished, drop the inlier matches that would put
    two keypoints of one image into one track."""
    if not job.consistent_tracks or state.n_done != len(todo):
        return
    if any(f.pair is not None for f in state.failed):
        return
    tic = time.perf_counter()
    finished = []
    for i, j in state.selected.tolist():
        a, b = state.image_ids[i], state.image_ids[j]
        if a is not None and b is not None:
            finished.append((a, b))
    state.n_dropped = writer.make_tracks_consistent(finished)
    state.tracks_checked = True
    state.stage_times["tracks"] = time.perf_counter() - tic


def _summary(job: _Job, state: _State, seconds: float) -> CollectionSummary:
    stage_times = dict(state.stage_times, total=seconds)
    n_failed = sum(1 for f in state.failed if f.pair is not None)
    status: Status
    if state.interrupted:
        status = "interrupted"
        message = (
            f"interrupted: {state.n_done} pairs written to {job.database} by this run; run "
            "again to match the rest"
        )
    elif n_failed or state.skipped:
        status = "not_run"
        message = (
            f"not_run: {n_failed} pairs failed and {len(state.skipped)} have an unreadable "
            "image; a second run tries them again"
        )
    else:
        status = "completed"
        message = f"completed: {len(state.selected)} pairs finished in {job.database}"
    return CollectionSummary(
        status=status,
        message=message,
        names=tuple(job.names),
        image_ids=tuple(state.image_ids),
        image_pairs=state.selected,
        n_done=state.n_done,
        n_skipped=len(state.skipped) + state.n_already,
        n_already=state.n_already,
        failed=tuple(state.failed),
        skipped=tuple(state.skipped),
        few_features=tuple(state.few),
        n_matches=state.n_matches,
        n_inliers=state.n_inliers,
        n_workers=state.n_workers,
        n_dropped=state.n_dropped,
        tracks_checked=state.tracks_checked,
        time=seconds,
        stage_times=stage_times,
        task_time=state.task_time,
        database=job.database,
        matches_file=job.matches_file if not state.interrupted else None,
        image_root=job.root,
    )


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


def _read_or_path(path: str) -> Any:
    """``(path, bytes)`` of a readable file; the path itself otherwise (the task reports
    it)."""
    try:
        with open(path, "rb") as fh:
            return (path, fh.read())
    except OSError:
        return path
