"""Baselines that globalmatch is compared with, kept beside the library so that benchmarks and
users run exactly the same code.

- :mod:`globalmatch.baselines.correlation`: local (greedy) correlation matching, Torr's
  greedy matching + least-median-of-squares fundamental matrix, and today's common practice,
  mutual nearest neighbours + ratio test + RANSAC (Maciel & Costeira 2003, Sec. 4.1.2).
- :mod:`globalmatch.baselines.point_registration`: ICP (affine and rigid), Scott & Longuet-Higgins and
  Shapiro & Brady (Secs. 4.3-4.4).
- :mod:`globalmatch.baselines.highs`: HiGHS (a general MIP solver) on the trinocular
  option model, the exact peer of :func:`globalmatch.solve_trinocular` (Sec. 4.2).

They are baselines: apart from the MIP peer, they make no optimality claim and return no
certificate.
"""
