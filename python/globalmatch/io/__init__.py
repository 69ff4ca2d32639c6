"""File formats: read and write the data that the solvers and pipelines take.

- :mod:`globalmatch.io.ply`: PLY point clouds (:func:`read_ply`, :func:`write_ply`,
  :class:`PointCloud`).
- :mod:`globalmatch.io.points`: plain-text point lists (:func:`read_points`,
  :func:`write_points`).
- :mod:`globalmatch.io.vgg`: Oxford VGG multi-view data sets (:func:`read_vgg_views`,
  :class:`MultiView`).
- :mod:`globalmatch.io.qaplib`: QAPLIB instances and solutions (:func:`read_instance`,
  :func:`read_dat`, :func:`read_sln`, :class:`QAPInstance`).
- :mod:`globalmatch.io.dd`: graph-matching ``.dd`` files of libmpopt / gmbench
  (:func:`read_dd`, :func:`write_dd`, :class:`DDFile`).
"""

from globalmatch.io.dd import DDFile, read_dd, write_dd
from globalmatch.io.ply import PointCloud, read_ply, write_ply
from globalmatch.io.points import read_points, write_points
from globalmatch.io.qaplib import QAPInstance, qap_cost, read_dat, read_instance, read_sln
from globalmatch.io.vgg import MultiView, read_vgg_views

__all__ = [
    "DDFile",
    "MultiView",
    "PointCloud",
    "QAPInstance",
    "qap_cost",
    "read_dat",
    "read_dd",
    "read_instance",
    "read_ply",
    "read_points",
    "read_sln",
    "read_vgg_views",
    "write_dd",
    "write_ply",
    "write_points",
]
