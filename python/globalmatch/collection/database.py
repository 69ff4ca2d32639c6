"""The single writer of a collection's results: a COLMAP database (through pycolmap) and the
matches file."""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["ColmapWriter", "import_pycolmap", "read_matches_file", "write_matches_file"]


def import_pycolmap() -> Any:
    """pycolmap, or an ImportError that names the extra to install."""
    try:
        import pycolmap
    except ImportError as exc:
        raise ImportError(
            f"COLMAP databases need pycolmap ({exc}); install the extra: "
            'pip install "globalmatch[distributed]"'
        ) from None
    return pycolmap


class ColmapWriter:
    """Writes cameras, images, keypoints, descriptors, matches and two-view geometries.

    Only the process that runs :func:`globalmatch.collection.match_collection` holds one, so
    two workers never write at once. A pair is finished when its two-view geometry is in the
    database (it is written last, in the transaction of its chunk).

    Keypoints are stored in COLMAP's convention, the centre of the top-left pixel at
    ``(0.5, 0.5)`` (globalmatch's and OpenCV's put it at ``(0, 0)``).
    """

    def __init__(self, path: str, camera_model: str = "SIMPLE_PINHOLE") -> None:
        self.pycolmap = import_pycolmap()
        self.path = os.fspath(path)
        self.camera_model = camera_model
        self.db = self.pycolmap.Database.open(self.path)
        self._cameras: dict[tuple[int, int, float | None], int] = {}

    def close(self) -> None:
        """Close the database."""
        self.db.close()

    def _camera(self, width: int, height: int, focal: float | None) -> int:
        key = (width, height, None if focal is None else round(float(focal), 3))
        if key not in self._cameras:
            prior = focal is not None
            f = float(focal) if focal is not None else 1.2 * max(width, height)
            cam = self.pycolmap.Camera.create_from_model_name(
                0, self.camera_model, f, width, height
            )
            cam.has_prior_focal_length = prior
            self._cameras[key] = int(self.db.write_camera(cam))
        return self._cameras[key]

    def add_image(self, name: str, record: dict[str, Any], features: dict[str, Any]) -> int:
        """The image's id, written with its camera, keypoints and descriptors when new; an
        image already there must have the same number of keypoints."""
        pc = self.pycolmap
        old = self.db.read_image_with_name(name)
        n = len(features["points"])
        if old is not None:
            image_id = int(old.image_id)
            have = int(self.db.num_keypoints_for_image(image_id))
            if have != n:
                raise ValueError(
                    f"`database` {self.path} holds {have} keypoints for {name}, the features "
                    f"computed now have {n}: use a new database, or the options it was made with"
                )
            cam = self.db.read_camera(old.camera_id)
            focal = float(cam.focal_length) if cam.has_prior_focal_length else None
            self._cameras.setdefault(
                (int(cam.width), int(cam.height), None if focal is None else round(focal, 3)),
                int(cam.camera_id),
            )
            return image_id
        camera_id = self._camera(record["width"], record["height"], record.get("focal"))
        image_id = int(self.db.write_image(pc.Image(name=name, camera_id=camera_id)))
        kp = np.asarray(features["points"], dtype=np.float32).reshape(-1, 2) + 0.5
        self.db.write_keypoints(image_id, kp)
        desc = np.asarray(features["descriptors"])
        width = desc.shape[1] if desc.ndim == 2 else 128
        kind = pc.FeatureExtractorType.UNDEFINED
        if desc.dtype != np.uint8:  # OpenCV's SIFT: integers 0..255 stored as float32
            desc = np.clip(np.rint(desc), 0, 255)
            kind = pc.FeatureExtractorType.SIFT
        desc = np.ascontiguousarray(desc, dtype=np.uint8).reshape(n, width)
        self.db.write_descriptors(image_id, pc.FeatureDescriptors(kind, desc))
        return image_id

    def is_done(self, id1: int, id2: int) -> bool:
        """The pair's two-view geometry is there; a pair with matches but none (a run that
        stopped between the two writes) has its matches removed so it is matched again."""
        if self.db.exists_two_view_geometry(id1, id2):
            return True
        if self.db.exists_matches(id1, id2):
            self.db.delete_matches(id1, id2)
        return False

    def write_chunk(self, results: Sequence[tuple[int, int, dict[str, Any]]]) -> None:
        """Write the matches and two-view geometries of ``(id1, id2, record)`` in one
        transaction; records already written (a chunk that ran twice) are skipped."""
        pc = self.pycolmap
        with pc.DatabaseTransaction(self.db):
            for id1, id2, rec in results:
                if self.db.exists_two_view_geometry(id1, id2):
                    continue
                if self.db.exists_matches(id1, id2):
                    self.db.delete_matches(id1, id2)
                matches = np.ascontiguousarray(rec["matches"], dtype=np.uint32).reshape(-1, 2)
                self.db.write_matches(id1, id2, matches)
                tvg = pc.TwoViewGeometry()
                conf = pc.TwoViewGeometryConfiguration
                if rec["model"] == "fundamental":
                    tvg.config = conf.UNCALIBRATED
                    tvg.F = np.asarray(rec["matrix"], dtype=np.float64)
                elif rec["model"] == "homography":
                    tvg.config = conf.PLANAR_OR_PANORAMIC
                    tvg.H = np.asarray(rec["matrix"], dtype=np.float64)
                else:
                    tvg.config = conf.UNDEFINED
                inl = np.ascontiguousarray(rec["inliers"], dtype=np.uint32).reshape(-1, 2)
                tvg.inlier_matches = inl
                self.db.write_two_view_geometry(id1, id2, tvg)

    def make_tracks_consistent(self, pairs: Sequence[tuple[int, int]]) -> int:
        """Drop the inlier matches of ``pairs`` (image id pairs, finished) that would put two
        keypoints of one image into one track; returns how many were dropped.

        The inlier matches of all the pairs are links between keypoints; their connected
        components are the tracks the mapper triangulates. A track with two keypoints of one
        image holds a wrong match (to the wrong one of two similar points along the epipolar
        line, which no two-view test rejects). The links are taken from the most similar
        descriptors to the least (ties: pair order, then match order) and a link is dropped
        when its two tracks share an image (``globalmatch._core.conflict_free_tracks``).
        Consistent tracks keep every link, so a second pass drops nothing. The pairs whose
        links change get their two-view geometry rewritten, in one transaction. Descriptors
        are compared by Euclidean distance (SIFT) or Hamming distance (ORB), read a few
        images at a time.
        """
        from globalmatch import _core

        pc = self.pycolmap
        ids = sorted({a for ab in pairs for a in ab})
        if not pairs or not ids:
            return 0
        counts = [int(self.db.num_keypoints_for_image(a)) for a in ids]
        offset = dict(zip(ids, np.concatenate([[0], np.cumsum(counts)[:-1]]).tolist()))
        image = np.repeat(np.arange(len(ids), dtype=np.uint32), counts)
        sift = pc.FeatureExtractorType.SIFT

        @functools.lru_cache(maxsize=256)  # a few images at a time, not the collection's
        def descriptors(a: int) -> np.ndarray:
            d = self.db.read_descriptors(a)
            data = np.asarray(d.data)
            if d.type != sift and data.dtype == np.uint8 and data.shape[1] == 32:
                return np.unpackbits(data, axis=1).astype(np.float32)  # ORB: Hamming
            return data.astype(np.float32)

        geos, us, vs, dist = [], [], [], []
        for a, b in pairs:
            g = self.db.read_two_view_geometry(a, b)
            m = np.asarray(g.inlier_matches, dtype=np.int64).reshape(-1, 2)
            geos.append(g)
            us.append(offset[a] + m[:, 0])
            vs.append(offset[b] + m[:, 1])
            diff = descriptors(a)[m[:, 0]] - descriptors(b)[m[:, 1]]
            dist.append(np.einsum("ij,ij->i", diff, diff))
        descriptors.cache_clear()
        sizes = np.array([len(u) for u in us])
        d = np.concatenate(dist) if dist else np.empty(0)
        order = np.argsort(d, kind="stable").astype(np.uint32)
        keep = _core.conflict_free_tracks(
            image,
            np.concatenate(us).astype(np.uint32),
            np.concatenate(vs).astype(np.uint32),
            order,
        )
        bounds = np.concatenate([[0], np.cumsum(sizes)])
        dropped = 0
        with pc.DatabaseTransaction(self.db):
            for t, ((a, b), g) in enumerate(zip(pairs, geos)):
                k = keep[bounds[t] : bounds[t + 1]]
                if k.all():
                    continue
                dropped += int((~k).sum())
                inl = np.asarray(g.inlier_matches, dtype=np.uint32).reshape(-1, 2)
                g.inlier_matches = np.ascontiguousarray(inl[k])
                self.db.update_two_view_geometry(a, b, g)
        return dropped

    def read_pair(self, id1: int, id2: int) -> tuple[np.ndarray, np.ndarray, int]:
        """``(matches, inlier matches, config)`` of a finished pair, columns in the order
        ``(id1, id2)``."""
        m = np.asarray(self.db.read_matches(id1, id2), dtype=np.uint32).reshape(-1, 2)
        tvg = self.db.read_two_view_geometry(id1, id2)
        inl = np.asarray(tvg.inlier_matches, dtype=np.uint32).reshape(-1, 2)
        return m, inl, int(tvg.config)

    def keypoints(self, image_id: int) -> np.ndarray:
        """The image's keypoints ``(x, y)`` in globalmatch's convention."""
        kp = np.asarray(self.db.read_keypoints(image_id), dtype=np.float64)
        return kp[:, :2] - 0.5


def write_matches_file(
    path: str,
    writer: ColmapWriter,
    names: Sequence[str],
    image_ids: Sequence[int | None],
    pairs: np.ndarray,
) -> int:
    """Write the finished pairs among ``pairs`` to an npz file (see
    :func:`read_matches_file`); returns the number of pairs written."""
    done = []
    matches, inliers = [], []
    for i, j in pairs.tolist():
        a, b = image_ids[i], image_ids[j]
        if a is None or b is None or not writer.db.exists_two_view_geometry(a, b):
            continue
        m, inl, _ = writer.read_pair(a, b)
        done.append((i, j))
        matches.append(m)
        inliers.append(inl)
    kps = [writer.keypoints(a) if a is not None else np.empty((0, 2)) for a in image_ids]
    np.savez_compressed(
        path,
        names=np.array(list(names), dtype=str),
        keypoints=np.concatenate(kps) if kps else np.empty((0, 2)),
        keypoint_offsets=np.concatenate([[0], np.cumsum([len(k) for k in kps])]).astype(np.int64),
        pairs=np.array(done, dtype=np.int64).reshape(-1, 2),
        matches=np.concatenate(matches).astype(np.int64) if matches else np.empty((0, 2), np.int64),
        match_offsets=np.concatenate([[0], np.cumsum([len(m) for m in matches])]).astype(np.int64),
        inliers=np.concatenate(inliers).astype(np.int64) if inliers else np.empty((0, 2), np.int64),
        inlier_offsets=np.concatenate([[0], np.cumsum([len(m) for m in inliers])]).astype(np.int64),
    )
    return len(done)


def read_matches_file(path: str) -> dict[str, Any]:
    """The content of a matches file of :func:`globalmatch.collection.match_collection`.

    Returns
    -------
    dict
        ``names`` (list of str, the images in order), ``keypoints`` (list of ``(N_i, 2)``
        float64, ``(x, y)``), ``pairs`` (``(P, 2)`` image indices) and, for every pair in the
        order of ``pairs``, ``matches`` and ``inliers`` (lists of ``(K, 2)`` int64 keypoint
        indices into the two images; ``inliers`` are those that fit its geometry).
    """
    with np.load(os.fspath(path)) as f:
        ko, mo, io_ = f["keypoint_offsets"], f["match_offsets"], f["inlier_offsets"]
        kp, m, inl = f["keypoints"], f["matches"], f["inliers"]
        return {
            "names": [str(s) for s in f["names"]],
            "keypoints": [kp[ko[t] : ko[t + 1]] for t in range(len(ko) - 1)],
            "pairs": f["pairs"],
            "matches": [m[mo[t] : mo[t + 1]] for t in range(len(mo) - 1)],
            "inliers": [inl[io_[t] : io_[t + 1]] for t in range(len(io_) - 1)],
        }
