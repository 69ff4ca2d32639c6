"""globalmatch.collection: pair selection, the COLMAP database against direct per-pair calls,
an external Dask cluster (2 worker processes started here), a worker killed mid-run, an
interrupted and resumed run, a corrupt image and an image without features, the CLI."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

from globalmatch.collection import select_pairs

# Ten CMU hotel frames, five apart, each with its next three: 24 pairs.
FRAMES = list(range(0, 50, 5))
PAIRS = "sequential:3"
N_POINTS = 500


def _frames(data_dir: Path) -> list[str]:
    root = data_dir / "cmu_hotel" / "images"
    if not root.is_dir():
        pytest.skip(f"no CMU hotel frames at {root}")
    return [str(root / f"hotel.seq{k}.png") for k in FRAMES]


# ---------------------------------------------------------------- pair selection (no extra)


def test_sequential_pairs_are_each_image_with_its_next_w():
    for n, w in [(1, 3), (5, 1), (7, 3), (6, 10)]:
        expected = sorted((i, j) for i, j in combinations(range(n), 2) if j - i <= w)
        assert [tuple(p) for p in select_pairs(n, f"sequential:{w}").tolist()] == expected


def test_exhaustive_and_given_pairs():
    assert [tuple(p) for p in select_pairs(5, "exhaustive").tolist()] == list(
        combinations(range(5), 2)
    )
    given = select_pairs(6, [(4, 2), (2, 4), (0, 5), (1, 3)])
    assert given.tolist() == [[0, 5], [1, 3], [2, 4]]
    assert given.dtype == np.int64
    assert select_pairs(3, []).shape == (0, 2)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("sequential", "sequential:N needs a positive whole number"),
        ("sequential:0", "sequential:N needs a positive whole number"),
        ("retrieval:x", "retrieval:N needs a positive whole number"),
        ("vocab", "must be 'sequential:W', 'exhaustive', 'retrieval:K'"),
        ([(0, 0)], "with itself"),
        ([(0, 7)], "outside 0..3"),
        ([(0, 1, 2)], "must hold \\(i, j\\) pairs"),
        ("retrieval:2", "needs the images' `descriptors`"),
    ],
)
def test_bad_pair_specifications_name_the_argument(spec, message):
    with pytest.raises(ValueError, match=message):
        select_pairs(4, spec)


def test_retrieval_pairs_images_of_the_same_scene(data_dir):
    """Three hotel frames and three Merton College views: each image's two most similar
    images by bag of words are the other two of its scene."""
    pytest.importorskip("sklearn")
    cv2 = pytest.importorskip("cv2")
    hotel = [data_dir / "cmu_hotel" / "images" / f"hotel.seq{k}.png" for k in (0, 15, 30)]
    merton = [data_dir / "vgg_merton_college1" / "images" / f"00{k}.jpg" for k in (1, 2, 3)]
    paths = hotel + merton
    if not all(p.is_file() for p in paths):
        pytest.skip("hotel or Merton College images missing")
    sift = cv2.SIFT_create(nfeatures=500)
    descs = [
        sift.detectAndCompute(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE), None)[1] for p in paths
    ]
    pairs = select_pairs(6, "retrieval:2", descriptors=descs)
    assert pairs.tolist() == [[0, 1], [0, 2], [1, 2], [3, 4], [3, 5], [4, 5]]


# ---------------------------------------------------------------- runs (needs the extra)


@pytest.fixture(scope="module")
def extra():
    pytest.importorskip("distributed")
    pytest.importorskip("pycolmap")


def _dask_cli() -> str:
    path = Path(sys.executable).with_name("dask")
    return str(path) if path.is_file() else (shutil.which("dask") or "dask")


class Cluster:
    """A scheduler and workers, each its own ``dask`` process, started by the test
    (``options``: more command line options of both, e.g. TLS certificates)."""

    def __init__(
        self, tmp: Path, n_workers: int, options: tuple[str, ...] = (), security=None
    ) -> None:
        self.file = str(tmp / "scheduler.json")
        self.options = options
        self.procs: list[subprocess.Popen] = []
        self.scheduler = self._start(
            "scheduler", "--scheduler-file", self.file, "--port", "0", "--no-dashboard",
            *options,
        )  # fmt: skip
        deadline = time.monotonic() + 30
        while not os.path.isfile(self.file):
            if time.monotonic() > deadline or self.scheduler.poll() is not None:
                raise RuntimeError("the dask scheduler did not start")
            time.sleep(0.1)
        self.workers = [self.add_worker() for _ in range(n_workers)]
        from distributed import Client

        self.client = Client(scheduler_file=self.file, timeout="30s", security=security)
        self.client.wait_for_workers(n_workers, timeout=60)

    def _start(self, *args: str) -> subprocess.Popen:
        env = dict(os.environ, PYTHONWARNINGS="ignore")
        p = subprocess.Popen(
            [_dask_cli(), *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        )
        self.procs.append(p)
        return p

    def add_worker(self) -> subprocess.Popen:
        # No nanny: the process killed below is the worker itself, not restarted.
        return self._start(
            "worker", "--scheduler-file", self.file, "--nworkers", "1", "--nthreads", "1",
            "--no-nanny", "--no-dashboard", *self.options,
        )  # fmt: skip

    def close(self) -> None:
        self.client.close()
        for p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture(scope="module")
def cluster(extra, tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("dask"), 2)
    yield c
    c.close()


def _db_content(path: str) -> dict:
    """``{(name1, name2): (matches, inliers, config)}`` of every finished pair (its two-view
    geometry is there), and the keypoints by name."""
    import pycolmap

    db = pycolmap.Database.open(path)
    try:
        images = {im.image_id: os.path.basename(im.name) for im in db.read_all_images()}
        out = {}
        for a, b in combinations(sorted(images), 2):
            if db.exists_two_view_geometry(a, b):
                g = db.read_two_view_geometry(a, b)
                out[(images[a], images[b])] = (
                    np.asarray(db.read_matches(a, b)).reshape(-1, 2),
                    np.asarray(g.inlier_matches).reshape(-1, 2),
                    int(g.config),
                )
            else:  # no half-written pair
                assert not db.exists_matches(a, b)
        kps = {name: np.asarray(db.read_keypoints(i))[:, :2] for i, name in images.items()}
    finally:
        db.close()
    return {"pairs": out, "keypoints": kps}


def _conflicting_tracks(content: dict) -> int:
    """Tracks (connected components of the inlier matches, scipy) with two keypoints of one
    image."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    names = sorted(content["keypoints"])
    offset = dict(zip(names, np.cumsum([0] + [len(content["keypoints"][k]) for k in names])))
    image = np.concatenate([np.full(len(content["keypoints"][k]), t) for t, k in enumerate(names)])
    rows, cols = [], []
    for (a, b), (_, inl, _) in content["pairs"].items():
        rows.append(offset[a] + inl[:, 0].astype(np.int64))
        cols.append(offset[b] + inl[:, 1].astype(np.int64))
    r, c = np.concatenate(rows), np.concatenate(cols)
    g = coo_matrix((np.ones(len(r)), (r, c)), shape=(len(image), len(image)))
    _, label = connected_components(g, directed=False)
    per = np.unique(np.column_stack([label, image]), axis=0)
    return int((np.bincount(per[:, 0]) < np.bincount(label)).sum())


@pytest.fixture(scope="module")
def local_run(extra, data_dir, tmp_path_factory):
    """The reference: the default local cluster (client=None), one worker."""
    from globalmatch.collection import match_collection

    tmp = tmp_path_factory.mktemp("local")
    images = _frames(data_dir)
    db = str(tmp / "local.db")
    summary = match_collection(
        images, database=db, pairs=PAIRS, n_workers=1, n_points=N_POINTS,
        matches_file=str(tmp / "local.npz"),
    )  # fmt: skip
    return images, db, summary, _db_content(db)


def test_database_holds_what_a_direct_call_per_pair_gives(local_run):
    import cv2
    import pycolmap

    from globalmatch.collection import read_matches_file
    from globalmatch.images.two_view import _opencv_features, match_images

    images, _, summary, content = local_run
    assert summary.n_done == 24 and summary.n_failed == 0 and summary.n_already == 0
    assert summary.status == "completed" and summary.success
    assert len(content["pairs"]) == 24
    grays = [cv2.imread(p, cv2.IMREAD_GRAYSCALE) for p in images]
    feats = [_opencv_features(g, "sift", N_POINTS) for g in grays]
    names = [os.path.basename(p) for p in images]
    for t, name in enumerate(names):  # COLMAP's pixel centres: +0.5
        np.testing.assert_allclose(content["keypoints"][name], feats[t][0] + 0.5, atol=1e-4)
    n_inliers = n_dropped = 0
    for i, j in select_pairs(len(images), PAIRS).tolist():
        ref = match_images(
            grays[i], grays[j], points1=feats[i][0], points2=feats[j][0],
            descriptors1=feats[i][3], descriptors2=feats[j][3], model="fundamental",
        )  # fmt: skip
        m, inl, config = content["pairs"][(names[i], names[j])]
        np.testing.assert_array_equal(m, ref.pairs)
        # The track check only drops inliers, and keeps their order.
        geo_inl = ref.pairs[ref.geometry.inliers]
        kept = (geo_inl[:, None, :] == inl[None, :, :]).all(axis=2).any(axis=1)
        np.testing.assert_array_equal(geo_inl[kept], inl)
        n_dropped += len(geo_inl) - len(inl)
        conf = pycolmap.TwoViewGeometryConfiguration
        want = (
            conf.UNCALIBRATED if ref.geometry.model == "fundamental" else conf.PLANAR_OR_PANORAMIC
        )
        assert config == int(want)
        assert len(inl) > 100  # neighbouring hotel frames
        n_inliers += len(geo_inl)
    assert summary.n_inliers == n_inliers
    assert summary.tracks_checked and summary.n_dropped == n_dropped
    assert 0 <= n_dropped < 0.05 * n_inliers
    assert _conflicting_tracks(content) == 0
    # The matches file holds the same.
    f = read_matches_file(summary.matches_file)
    assert f["names"] == names
    for t, (i, j) in enumerate(f["pairs"].tolist()):
        m, inl, _ = content["pairs"][(names[i], names[j])]
        np.testing.assert_array_equal(f["matches"][t], m)
        np.testing.assert_array_equal(f["inliers"][t], inl)
    np.testing.assert_allclose(f["keypoints"][0], feats[0][0], atol=1e-4)


def test_pycolmap_maps_from_the_database(local_run, tmp_path):
    from globalmatch.collection import reconstruct

    images, db, summary, _ = local_run
    work = str(tmp_path / "copy.db")
    shutil.copy(db, work)
    rec = reconstruct(work, summary.image_root, tmp_path / "model")
    assert rec.n_images == len(images)
    # Ten frames span a small rotation of this narrow-field sequence (the benchmark maps all
    # 101): most register, with a reprojection error near 1 px.
    assert rec.n_registered >= 8 and rec.n_points3D >= 200
    assert 0 < rec.mean_reprojection_error < 1.5
    for f in ("cameras.bin", "images.bin", "points3D.bin", "reconstruction.png"):
        assert (tmp_path / "model" / f).is_file()


def test_external_scheduler_gives_the_same_database(local_run, cluster, tmp_path):
    from globalmatch.collection import match_collection

    images, _, _, ref = local_run
    db = str(tmp_path / "ext.db")
    summary = match_collection(
        images, database=db, pairs=PAIRS, client=cluster.client, n_points=N_POINTS,
        chunk_size=4,
    )  # fmt: skip
    assert summary.n_workers == 2 and summary.n_done == 24
    # Both worker processes did work: each has features in its memory-less record of tasks.
    content = _db_content(db)
    assert content["pairs"].keys() == ref["pairs"].keys()
    for key, (m, inl, config) in ref["pairs"].items():
        np.testing.assert_array_equal(content["pairs"][key][0], m)
        np.testing.assert_array_equal(content["pairs"][key][1], inl)
        assert content["pairs"][key][2] == config


def test_interrupted_run_resumes_without_matching_a_finished_pair_again(
    local_run, cluster, tmp_path
):
    from globalmatch.collection import match_collection

    images, _, _, ref = local_run
    db = str(tmp_path / "resume.db")
    first: list[tuple[int, int]] = []

    def stop_after_six(pair, record):
        first.append(pair)
        if len(first) == 6:
            raise KeyboardInterrupt

    options = dict(pairs=PAIRS, client=cluster.client, n_points=N_POINTS, chunk_size=2)
    # Ctrl-C is an outcome: the summary says so, with what was written.
    stopped = match_collection(images, database=db, callback=stop_after_six, **options)
    assert stopped.status == "interrupted" and not stopped.success
    assert stopped.n_done == 6 and not stopped.tracks_checked
    kept = _db_content(db)["pairs"]
    # Whole chunks are written: the interrupt came after the 6th pair of 3 chunks.
    assert len(kept) == 6
    second: list[tuple[int, int]] = []
    summary = match_collection(
        images, database=db, callback=lambda p, r: second.append(p), **options
    )
    assert summary.n_already == len(kept)
    assert summary.n_done == 24 - len(kept) == len(second)
    assert summary.status == "completed" and summary.success
    names = [os.path.basename(p) for p in images]
    assert not {(names[i], names[j]) for i, j in second} & kept.keys()
    content = _db_content(db)["pairs"]
    assert content.keys() == ref["pairs"].keys()
    # The track check ran once, on the whole: the same inliers as the run in one go.
    assert summary.tracks_checked and summary.n_dropped > 0
    for key, (m, inl, _) in ref["pairs"].items():
        np.testing.assert_array_equal(content[key][0], m)
        np.testing.assert_array_equal(content[key][1], inl)
    # A third run finds everything done; the tracks are consistent, nothing more is dropped.
    again = match_collection(images, database=db, **options)
    assert again.n_done == 0 and again.n_already == 24
    assert again.tracks_checked and again.n_dropped == 0


def test_killing_a_worker_mid_run_loses_and_duplicates_nothing(local_run, cluster, tmp_path):
    from globalmatch.collection import match_collection

    images, _, _, ref = local_run
    before = set(cluster.client.scheduler_info()["workers"])
    victim = cluster.add_worker()
    cluster.client.wait_for_workers(3, timeout=60)
    (address,) = set(cluster.client.scheduler_info()["workers"]) - before
    written: list[tuple[int, int]] = []
    held: list[int] = []

    def kill_on_first(pair, record):
        if not written:
            # The victim holds tasks when it dies.
            held.append(len(cluster.client.processing().get(address, ())))
            os.kill(victim.pid, signal.SIGKILL)
        written.append(pair)

    db = str(tmp_path / "kill.db")
    summary = match_collection(
        images, database=db, pairs=PAIRS, client=cluster.client, n_points=N_POINTS,
        chunk_size=1, callback=kill_on_first,
    )  # fmt: skip
    victim.wait(timeout=10)
    assert victim.returncode == -signal.SIGKILL
    assert held and held[0] >= 1
    assert summary.n_done == 24 and summary.n_failed == 0
    assert len(written) == len(set(written)) == 24
    content = _db_content(db)["pairs"]
    assert content.keys() == ref["pairs"].keys()
    for key, (m, inl, _) in ref["pairs"].items():
        np.testing.assert_array_equal(content[key][0], m)
        np.testing.assert_array_equal(content[key][1], inl)


def test_corrupt_image_is_skipped_and_a_blank_one_kept_with_zero_matches(
    local_run, cluster, tmp_path
):
    import cv2

    from globalmatch.collection import match_collection

    images, _, _, ref = local_run
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4)
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 512), 128, np.uint8))
    paths = [*images[:4], str(broken), str(blank)]
    db = str(tmp_path / "bad.db")
    # The bytes are read here and sent to the workers (the broken file's too).
    summary = match_collection(
        paths, database=db, pairs="exhaustive", client=cluster.client, n_points=N_POINTS,
        send_bytes=True,
    )  # fmt: skip
    # 15 pairs: 5 with the broken image skipped, the other 10 written (4 of them with the
    # blank image, which has no feature).
    assert [f.image for f in summary.failed] == [4]
    assert "cannot decode" in summary.failed[0].reason
    assert len(summary.skipped) == 5 and all(4 in f.pair for f in summary.skipped)
    assert summary.n_done == 10 and summary.n_skipped == 5
    assert summary.few_features == (5,)
    assert summary.status == "not_run" and not summary.success  # the next run retries
    assert "broken.png" in summary.report()
    content = _db_content(db)
    assert len(content["pairs"]) == 10
    assert len(content["keypoints"]["blank.png"]) == 0
    for (a, b), (m, inl, config) in content["pairs"].items():
        if "blank.png" in (a, b):
            assert len(m) == len(inl) == 0 and config == 0  # UNDEFINED
        else:
            assert len(inl) > 0
            if (a, b) in ref["pairs"]:
                np.testing.assert_array_equal(m, ref["pairs"][(a, b)][0])


def test_cli_match_collection_resumes_and_reconstructs(local_run, cluster, tmp_path, capsys):
    from globalmatch.cli import main

    images, _, _, ref = local_run
    db = str(tmp_path / "cli.db")
    args = [
        "match-collection", *images, "--database", db, "--pairs", PAIRS,
        "--scheduler", cluster.file, "--features", str(N_POINTS), "--no-progress",
    ]  # fmt: skip
    assert main([*args, "--matches-file", str(tmp_path / "m.npz")]) == 0
    out = capsys.readouterr().out
    assert "10 images, 24 pairs: 24 matched, 0 skipped" in out
    assert (tmp_path / "m.npz").is_file()
    assert main([*args, "--reconstruct", str(tmp_path / "model")]) == 0
    out = capsys.readouterr().out
    assert "24 pairs: 0 matched, 24 skipped (24 already in the database)" in out
    assert "images registered" in out and "picture:" in out
    assert (tmp_path / "model" / "points3D.bin").is_file()
    assert (tmp_path / "model" / "reconstruction.png").is_file()
    assert _db_content(db)["pairs"].keys() == ref["pairs"].keys()


@pytest.mark.parametrize(
    ("extra_args", "message"),
    [
        (["--pairs", "sometimes"], "must be 'sequential:W'"),
        (["--scheduler", "nowhere"], "`scheduler` must be an address"),
    ],
)
def test_cli_errors(local_run, tmp_path, capsys, extra_args, message):
    from globalmatch.cli import main

    images = local_run[0]
    code = main(
        ["match-collection", *images[:2], "--database", str(tmp_path / "x.db"), *extra_args]
    )
    assert code == 2
    assert message in capsys.readouterr().err


def test_cli_missing_image(tmp_path, capsys):
    from globalmatch.cli import main

    code = main(["match-collection", str(tmp_path / "nope.png"), "--database", "x.db"])
    assert code == 2
    assert "no such file" in capsys.readouterr().err


def test_unknown_matcher_option_is_a_type_error(extra, tmp_path):
    from globalmatch.collection import match_collection

    with pytest.raises(TypeError, match="unknown matcher options \\['ratios'\\]"):
        match_collection([], database=str(tmp_path / "x.db"), ratios=0.5)


@pytest.mark.parametrize(
    ("options", "error", "message"),
    [
        ({"security": "cert.pem"}, TypeError, "`security` must be a distributed.Security"),
        ({"dashboard": 8787}, TypeError, "`dashboard` must be an address"),
        ({"scheduler": 8786}, TypeError, "`scheduler` must be an address"),
        ({"client": object(), "scheduler": "tcp://127.0.0.1:1"}, ValueError, "not both"),
        ({"callback": 3}, TypeError, "`callback` must be callable"),
        ({"dashboard": "127.0.0.1:8787", "scheduler": "x.json"}, ValueError, "serves its own"),
    ],
)
def test_bad_cluster_options_name_the_argument(extra, tmp_path, options, error, message):
    from globalmatch.collection import match_collection

    with pytest.raises(error, match=message):
        match_collection([], database=str(tmp_path / "x.db"), **options)
    assert not (tmp_path / "x.db").exists()  # refused before any work


def test_exif_focal_length_becomes_a_camera_prior(extra, tmp_path):
    """A JPEG with EXIF FocalLengthIn35mmFilm = 50 mm: f = 50 / 36 * (larger side) px, a
    camera of its own with the prior; images without EXIF share COLMAP's default guess."""
    import io

    import pycolmap
    from PIL import Image

    from globalmatch.collection.database import ColmapWriter
    from globalmatch.collection.tasks import extract_features, load_features, read_gray

    pixels = (np.random.default_rng(0).random((60, 80)) * 255).astype(np.uint8)
    exif = Image.Exif()
    exif.get_ifd(0x8769)[0xA405] = 50
    buf = io.BytesIO()
    Image.fromarray(pixels).save(buf, format="JPEG", exif=exif.tobytes())
    plain = io.BytesIO()
    Image.fromarray(pixels).save(plain, format="PNG")
    _, focal, _ = read_gray(("a.jpg", buf.getvalue()))
    assert focal == pytest.approx(50 / 36 * 80)
    writer = ColmapWriter(str(tmp_path / "exif.db"))
    for t, (name, data) in enumerate(
        [("a.jpg", buf.getvalue()), ("b.png", plain.getvalue()), ("c.png", plain.getvalue())]
    ):
        rec = extract_features(t, (name, data), str(tmp_path))
        writer.add_image(name, rec, load_features(rec["cache"]))
    cams = {im.name: writer.db.read_camera(im.camera_id) for im in writer.db.read_all_images()}
    writer.close()
    assert cams["a.jpg"].has_prior_focal_length
    assert cams["a.jpg"].focal_length == pytest.approx(50 / 36 * 80)
    assert cams["b.png"].camera_id == cams["c.png"].camera_id != cams["a.jpg"].camera_id
    assert not cams["b.png"].has_prior_focal_length
    assert cams["b.png"].focal_length == pytest.approx(1.2 * 80)
    assert cams["b.png"].model == pycolmap.CameraModelId.SIMPLE_PINHOLE


def _finished_pairs(db: str) -> int:
    """Finished pairs, read by sqlite while another process writes (retried when locked)."""
    import sqlite3

    for _ in range(50):
        try:
            with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1) as con:
                return int(con.execute("SELECT count(*) FROM two_view_geometries").fetchone()[0])
        except sqlite3.OperationalError:  # not created yet, or locked
            time.sleep(0.05)
    return 0


def test_cli_ctrl_c_then_the_same_command_finishes(local_run, cluster, tmp_path, capsys):
    """SIGINT to a running ``globalmatch match-collection`` process: exit 130, the written
    pairs kept; the same command again matches only the others."""
    from globalmatch.cli import main

    images, _, _, ref = local_run
    db = str(tmp_path / "int.db")
    # All 45 pairs, one per task: the run lasts long enough to be interrupted.
    args = [
        "match-collection", *images, "--database", db, "--pairs", "exhaustive", "--scheduler",
        cluster.file, "--features", str(N_POINTS), "--chunk-size", "1", "--no-progress",
    ]  # fmt: skip
    proc = subprocess.Popen(
        [sys.executable, "-m", "globalmatch", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while _finished_pairs(db) < 3 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted:" in err and "run the same command again" in err
    kept = _finished_pairs(db)
    assert 3 <= kept < 45
    assert main(args) == 0
    out = capsys.readouterr().out
    assert f"{45 - kept} matched, {kept} skipped ({kept} already in the database)" in out
    content = _db_content(db)["pairs"]
    assert len(content) == 45
    for key, (m, _, _) in ref["pairs"].items():
        np.testing.assert_array_equal(content[key][0], m)


def test_failed_pairs_are_reported_not_written_and_retried(local_run, cluster, tmp_path):
    """A matcher error (here a bad ``ratio``, checked by guided_match on the workers) fails
    each pair with its reason and writes nothing; the next run matches them."""
    from globalmatch.collection import match_collection

    images = local_run[0][:4]
    db = str(tmp_path / "fail.db")
    options = dict(pairs="sequential:1", client=cluster.client, n_points=N_POINTS)
    bad = match_collection(images, database=db, ratio=-1.0, **options)
    assert bad.n_failed == 3 and bad.n_done == 0
    assert bad.status == "not_run" and not bad.success
    assert all("`ratio`" in f.reason for f in bad.failed)
    assert "failed: pair (0, 1)" in bad.report()
    assert _db_content(db)["pairs"] == {}
    good = match_collection(images, database=db, **options)
    assert good.n_done == 3 and good.n_already == 0 and good.n_failed == 0
    assert good.status == "completed"


def test_retrieval_pairs_in_a_run(local_run, cluster, tmp_path):
    """``pairs="retrieval:2"`` in a run: the pairs are those of select_pairs on the cached
    descriptors, each matched once."""
    from globalmatch.collection import match_collection
    from globalmatch.collection.tasks import _cache_path, load_features

    images = local_run[0][:6]
    db = str(tmp_path / "retrieval.db")
    summary = match_collection(
        images, database=db, pairs="retrieval:2", client=cluster.client, n_points=N_POINTS
    )
    cache = Path(db + ".features")
    # The cache files are named by a hash of the image's bytes and the options.
    descs = [
        load_features(_cache_path(str(cache), Path(p).read_bytes(), "sift", N_POINTS))[
            "descriptors"
        ]
        for p in images
    ]
    expected = select_pairs(6, "retrieval:2", descriptors=descs)
    np.testing.assert_array_equal(summary.image_pairs, expected)
    assert 6 <= len(expected) <= 12
    assert summary.n_done == len(expected) and summary.n_failed == 0
    assert len(_db_content(db)["pairs"]) == len(expected)


def test_track_check_core_errors_name_the_argument():
    from globalmatch import _core

    u32 = lambda *a: np.array(a, dtype=np.uint32)  # noqa: E731
    with pytest.raises(ValueError, match=r"`links`.*keypoint 5"):
        _core.conflict_free_tracks(u32(0, 1), u32(0), u32(5), u32(0))
    with pytest.raises(ValueError, match="same image"):
        _core.conflict_free_tracks(u32(0, 0), u32(0), u32(1), u32(0))
    with pytest.raises(ValueError, match="`order`"):
        _core.conflict_free_tracks(u32(0, 1), u32(0, 0), u32(1, 1), u32(1, 1))
    keep = _core.conflict_free_tracks(u32(0, 0, 1, 1), u32(0, 1, 0), u32(2, 3, 3), u32(0, 1, 2))
    np.testing.assert_array_equal(keep, [True, True, False])


# ---------------------------------------------------------------- what listens, and TLS


def _listening() -> set[tuple[int, str, int]]:
    """``(pid, address, port)`` of every listening socket of this process and its children."""
    import psutil

    me = psutil.Process()
    out = set()
    for proc in [me, *me.children(recursive=True)]:
        try:
            conns = proc.net_connections(kind="inet")
        except psutil.NoSuchProcess:  # a worker that just ended
            continue
        out.update(
            (proc.pid, c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN
        )
    return out


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize("dashboard", [False, True])
def test_the_local_cluster_listens_on_loopback_only(local_run, tmp_path, dashboard):
    """While a run on the default local cluster writes its pairs, every socket that this
    process and its worker processes listen on is bound to 127.0.0.1 (the scheduler, its
    HTTP server, the nanny, the worker); a dashboard asked for is served where asked."""
    pytest.importorskip("psutil")
    from globalmatch.collection import match_collection

    images = local_run[0][:3]
    port = _free_port() if dashboard else None
    before = _listening()
    seen: list[set[tuple[int, str, int]]] = []
    summary = match_collection(
        images, database=str(tmp_path / "lo.db"), pairs="sequential:1", n_workers=1,
        n_points=N_POINTS, chunk_size=1, callback=lambda p, r: seen.append(_listening()),
        dashboard=f"127.0.0.1:{port}" if dashboard else None,
    )  # fmt: skip
    assert summary.status == "completed" and len(seen) == 2
    during = seen[0] - before
    # The scheduler, its HTTP server and the nanny here; the worker and its HTTP server in
    # the worker process.
    assert len({pid for pid, _, _ in during}) == 2 and len(during) >= 4
    assert {ip for _, ip, _ in during} == {"127.0.0.1"}
    if dashboard:
        assert (os.getpid(), "127.0.0.1", port) in during


def _self_signed(tmp: Path) -> tuple[str, str]:
    """A self-signed certificate for 127.0.0.1 (also its own CA) and its key, PEM files."""
    import datetime
    import ipaddress

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "globalmatch test")])
    now = datetime.datetime.now(datetime.timezone.utc)
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=1))
        .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
        .add_extension(
            x509.SubjectAlternativeName(
                [x509.IPAddress(ipaddress.ip_address("127.0.0.1")), x509.DNSName("localhost")]
            ),
            critical=False,
        )
        .sign(key, hashes.SHA256())
    )
    cert_file, key_file = tmp / "cert.pem", tmp / "key.pem"
    cert_file.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    key_file.write_bytes(
        key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    )
    return str(cert_file), str(key_file)


@pytest.fixture(scope="module")
def tls_cluster(extra, tmp_path_factory):
    """A scheduler and a worker that speak TLS only (``tls://127.0.0.1``), certificates
    made here."""
    pytest.importorskip("cryptography")
    from distributed import Security

    tmp = tmp_path_factory.mktemp("tls")
    cert, key = _self_signed(tmp)
    options = ("--tls-ca-file", cert, "--tls-cert", cert, "--tls-key", key)
    security = Security(
        tls_ca_file=cert, tls_client_cert=cert, tls_client_key=key, require_encryption=True
    )
    c = Cluster(tmp, 1, (*options, "--protocol", "tls", "--host", "127.0.0.1"), security)
    c.cert, c.key, c.security = cert, key, security
    yield c
    c.close()


def test_a_tls_scheduler_with_its_certificates_gives_the_same_database(
    local_run, tls_cluster, tmp_path, capsys
):
    import json

    from globalmatch.cli import main
    from globalmatch.collection import match_collection

    images, _, _, ref = local_run
    with open(tls_cluster.file) as fh:
        assert json.load(fh)["address"].startswith("tls://127.0.0.1:")
    options = dict(pairs="sequential:1", n_points=N_POINTS, scheduler=tls_cluster.file)
    # Without the certificates: refused, naming the argument.
    with pytest.raises(ValueError, match=r"`scheduler` tls://127\.0\.0\.1:.*`security`"):
        match_collection(images[:3], database=str(tmp_path / "no.db"), **options)
    db = str(tmp_path / "tls.db")
    summary = match_collection(images[:3], database=db, security=tls_cluster.security, **options)
    assert summary.status == "completed" and summary.n_done == 2
    content = _db_content(db)["pairs"]
    names = [os.path.basename(p) for p in images[:3]]
    assert content.keys() == {(names[0], names[1]), (names[1], names[2])}
    for key, (m, _, _) in content.items():
        np.testing.assert_array_equal(m, ref["pairs"][key][0])
    # The command line: --tls-ca-file, --tls-cert, --tls-key.
    args = [
        "match-collection", *images[:3], "--database", str(tmp_path / "cli.db"), "--pairs",
        "sequential:1", "--features", str(N_POINTS), "--scheduler", tls_cluster.file,
        "--no-progress",
    ]  # fmt: skip
    assert main(args) == 2
    assert "speaks TLS" in capsys.readouterr().err
    tls = ["--tls-ca-file", tls_cluster.cert, "--tls-cert", tls_cluster.cert]
    assert main([*args, *tls, "--tls-key", tls_cluster.key]) == 0
    assert "completed: 3 images, 2 pairs: 2 matched" in capsys.readouterr().out
    assert main([*args, "--tls-key", tls_cluster.key]) == 2
    assert "TLS needs --tls-ca-file" in capsys.readouterr().err
