"""Array-level solvers over the Rust core: functions in, frozen results out.

- :func:`solve_assignment`: k-cardinality, row-complete or free linear assignment on a sparse
  support, with its LP certificate and the optimal cost for every number of pairs.
- :class:`SparseCost`: a cost given only on its support (COO triplets).
- :class:`AssignmentResult`: what :func:`solve_assignment` returns.
"""

from globalmatch.solvers.assignment import AssignmentResult, SparseCost, solve_assignment

__all__ = ["AssignmentResult", "SparseCost", "solve_assignment"]
