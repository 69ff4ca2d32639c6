"""Instances of the public result classes, for ``tests/test_contract.py``.

Each module here exposes ``CASES``: a dict from a result class's qualified name (its module
and name, e.g. ``"globalmatch.solvers.assignment.AssignmentResult"``) to a list of functions of
no argument, each returning an instance made by a real public call on a small input. The
contract test finds every public result class in the package and fails when one has no case.
"""
