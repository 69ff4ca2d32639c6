"""Which pairs of a collection to match: sequential, exhaustive, by retrieval, or given."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["bag_of_words", "parse_pairs", "retrieval_pairs", "select_pairs", "selected_pairs"]

IntArray = NDArray[np.int64]


def parse_pairs(spec: object, n_images: int) -> tuple[str, int | None, IntArray | None]:
    """``(kind, number, explicit pairs)`` of a pair specification (see :func:`select_pairs`)."""
    if isinstance(spec, str):
        kind, _, arg = spec.partition(":")
        kind = kind.strip().lower()
        if kind == "exhaustive" and not arg:
            return "exhaustive", None, None
        if kind in ("sequential", "retrieval"):
            try:
                number = int(arg)
            except ValueError:
                number = 0
            if number < 1:
                raise ValueError(
                    f"`pairs` {spec!r}: {kind}:N needs a positive whole number N, e.g. '{kind}:5'"
                )
            return kind, number, None
        raise ValueError(
            "`pairs` must be 'sequential:W', 'exhaustive', 'retrieval:K' or a list of (i, j) "
            f"image index pairs, got {spec!r}"
        )
    arr = np.asarray(spec)
    if arr.size == 0:
        return "given", None, np.empty((0, 2), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != 2 or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(
            "`pairs` given as a list must hold (i, j) pairs of image indices, got an array of "
            f"shape {arr.shape} and dtype {arr.dtype}"
        )
    arr = arr.astype(np.int64)
    if arr.min() < 0 or arr.max() >= n_images:
        raise ValueError(f"`pairs` index images outside 0..{n_images - 1}")
    if np.any(arr[:, 0] == arr[:, 1]):
        raise ValueError("`pairs` pairs an image with itself")
    return "given", None, arr


def _canonical(pairs: IntArray) -> IntArray:
    """Each pair as ``(min, max)``, duplicates dropped, in lexicographic order."""
    if len(pairs) == 0:
        return np.empty((0, 2), dtype=np.int64)
    p = np.sort(pairs, axis=1)
    return np.unique(p, axis=0).astype(np.int64)


def select_pairs(
    n_images: int, pairs: object = "sequential:10", *, descriptors: Sequence[Any] | None = None
) -> IntArray:
    """The image pairs ``(i, j)``, ``i < j``, of a collection of ``n_images``.

    Parameters
    ----------
    n_images : int
        Number of images, in the order given.
    pairs : str or (P, 2) array_like of int, default "sequential:10"
        ``"sequential:W"``: each image with its next ``W``; ``"exhaustive"``: every pair;
        ``"retrieval:K"``: each image with its ``K`` most similar ones by a bag of visual
        words (:func:`retrieval_pairs`, needs ``descriptors``); or the pairs themselves.
    descriptors : sequence of (N_i, D) arrays, optional
        The local descriptors of each image, for ``"retrieval:K"``.

    Returns
    -------
    (P, 2) int64
        Sorted pairs, each once, ``i < j``.

    Examples
    --------
    >>> select_pairs(4, "sequential:2").tolist()
    [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]
    >>> select_pairs(3, "exhaustive").tolist()
    [[0, 1], [0, 2], [1, 2]]
    >>> select_pairs(5, [(3, 1), (1, 3), (0, 4)]).tolist()
    [[0, 4], [1, 3]]
    """
    if isinstance(n_images, bool) or not isinstance(n_images, (int, np.integer)) or n_images < 0:
        raise ValueError(f"`n_images` must be a whole number >= 0, got {n_images!r}")
    n = int(n_images)
    return selected_pairs(n, parse_pairs(pairs, n), descriptors)


def selected_pairs(
    n: int,
    spec: tuple[str, int | None, IntArray | None],
    descriptors: Sequence[Any] | None = None,
) -> IntArray:
    """The pairs of a specification already parsed by :func:`parse_pairs` (see
    :func:`select_pairs`)."""
    kind, number, given = spec
    if kind == "given":
        assert given is not None
        return _canonical(given)
    if kind == "exhaustive":
        i, j = np.triu_indices(n, k=1)
        return np.column_stack([i, j]).astype(np.int64)
    assert number is not None
    if kind == "sequential":
        out = [(i, j) for i in range(n) for j in range(i + 1, min(n, i + number + 1))]
        return np.array(out, dtype=np.int64).reshape(-1, 2)
    if descriptors is None:
        raise ValueError("`pairs='retrieval:K'` needs the images' `descriptors`")
    if len(descriptors) != n:
        raise ValueError(
            f"`descriptors` must hold one array per image ({n}), got {len(descriptors)}"
        )
    return retrieval_pairs(descriptors, number)


def bag_of_words(
    descriptors: Sequence[Any], *, n_words: int = 256, sample: int = 10000, rng: int = 0
) -> NDArray[np.float64]:
    r"""tf-idf bag-of-visual-words vectors of images, one unit row per image.

    The vocabulary is scikit-learn's k-means (``MiniBatchKMeans``, seeded) on at most
    ``sample`` descriptors drawn from all images; each descriptor votes for its nearest word;
    the counts are weighted by :math:`\log(N / n_w)` (``n_w`` images hold word ``w``) and
    normalised. Images without a descriptor get a zero row.
    """
    from sklearn.cluster import MiniBatchKMeans

    mats = [np.asarray(d, dtype=np.float32).reshape(len(d), -1) for d in descriptors]
    n = len(mats)
    nonempty = [m for m in mats if len(m)]
    if not nonempty:
        return np.zeros((n, 1))
    width = nonempty[0].shape[1]
    pool = np.concatenate(nonempty)
    gen = np.random.default_rng(rng)
    if len(pool) > sample:
        pool = pool[gen.choice(len(pool), sample, replace=False)]
    words = int(min(n_words, len(pool)))
    km = MiniBatchKMeans(n_clusters=words, random_state=rng, n_init=1, batch_size=4096)
    km.fit(pool)
    counts = np.zeros((n, words))
    for i, m in enumerate(mats):
        if len(m):
            counts[i] = np.bincount(km.predict(m.reshape(-1, width)), minlength=words)
    df = np.count_nonzero(counts, axis=0)
    idf = np.log(n / np.maximum(df, 1))
    vec = counts * idf
    norm = np.linalg.norm(vec, axis=1, keepdims=True)
    return np.divide(vec, norm, out=np.zeros_like(vec), where=norm > 0)


def retrieval_pairs(descriptors: Sequence[Any], k: int, **bow_options: Any) -> IntArray:
    """Each image paired with its ``k`` most similar images (cosine of :func:`bag_of_words`
    vectors, ties by index); pairs in both directions merged.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> a, b = rng.normal(0, 1, (50, 8)), rng.normal(5, 1, (50, 8))
    >>> retrieval_pairs([a, b, a + 0.01, b + 0.01], 1, n_words=8).tolist()
    [[0, 2], [1, 3]]
    """
    vec = bag_of_words(descriptors, **bow_options)
    n = len(vec)
    k = min(int(k), n - 1)
    if k < 1:
        return np.empty((0, 2), dtype=np.int64)
    sim = vec @ vec.T
    np.fill_diagonal(sim, -np.inf)
    idx = np.arange(n)
    out: list[tuple[int, int]] = []
    for i in range(n):
        order = np.lexsort((idx, -sim[i]))[:k]
        out.extend((i, int(j)) for j in order)
    return _canonical(np.array(out, dtype=np.int64))
