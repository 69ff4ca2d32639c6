"""Image collections: every chosen pair matched on Dask, into a COLMAP database.

:func:`match_collection` computes features once per image (Dask tasks, cached), matches the
selected pairs (:func:`select_pairs`: sequential, exhaustive, retrieval or given) in chunks
with the guided global matcher of :mod:`globalmatch.images.guided`, and writes the results
from one place to a COLMAP database (``pycolmap.Database``) and optionally an npz matches
file (:func:`read_matches_file`). Runs resume: finished pairs are not matched again.
:func:`reconstruct` runs pycolmap's incremental mapper on the database (options from
:func:`mapper_options`).

Needs the ``distributed`` extra (``pip install "globalmatch[distributed]"``: dask,
distributed, pycolmap, scikit-learn); Dask runs on one machine by default (a
``LocalCluster``), or on any cluster given as ``client=`` or ``scheduler=``.
"""

from globalmatch.collection.database import read_matches_file
from globalmatch.collection.pairs import bag_of_words, retrieval_pairs, select_pairs
from globalmatch.collection.reconstruction import (
    Reconstruction,
    mapper_options,
    plot_reconstruction,
    reconstruct,
)
from globalmatch.collection.run import (
    CollectionSummary,
    PairFailure,
    match_collection,
    open_client,
)

__all__ = [
    "CollectionSummary",
    "PairFailure",
    "Reconstruction",
    "bag_of_words",
    "mapper_options",
    "match_collection",
    "open_client",
    "plot_reconstruction",
    "read_matches_file",
    "reconstruct",
    "retrieval_pairs",
    "select_pairs",
]
