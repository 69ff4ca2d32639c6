"""Trinocular matching: the exact solver against brute force, HiGHS and the generic
branch-and-bound; the pipeline against synthetic and real (Merton College) ground truth."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp

import globalmatch as gm
from globalmatch.images.three_view import match_trinocular, pairwise_matches, trinocular_problem
from globalmatch.solvers.trinocular import chain_pairs

# --------------------------------------------------------------------------------------------
# instances and oracles


def random_problem(rng, n=(5, 5, 5), density=0.4, spread=(-1.0, 0.5), coupling=(-2.0, 1.5)):
    m12 = rng.random((n[0], n[1])) < density
    m23 = rng.random((n[1], n[2])) < density
    r12, c12 = np.nonzero(m12)
    r23, c23 = np.nonzero(m23)
    e, f = chain_pairs((r12, c12), (r23, c23), shape=n)
    keep = rng.random(len(e)) < 0.9  # some chains without a triplet cost (cost 0)
    return gm.TrinocularProblem(
        n,
        (r12, c12),
        rng.uniform(*spread, len(r12)),
        (r23, c23),
        rng.uniform(*spread, len(r23)),
        triplets=(e[keep], f[keep]),
        triplet_cost=rng.uniform(*coupling, int(keep.sum())),
    )


def matchings(rows, cols):
    """Every partial matching of the pairs, as position lists."""
    m = len(rows)
    out = []
    for mask in range(1 << m):
        chosen = [e for e in range(m) if mask >> e & 1]
        if len({rows[e] for e in chosen}) == len(chosen) == len({cols[e] for e in chosen}):
            out.append(chosen)
    return out


def brute_force(p: gm.TrinocularProblem) -> float:
    xs = matchings(*p.pairs12)
    ys = matchings(*p.pairs23)
    return min(p.value(x, y) for x, y in itertools.product(xs, ys))


def highs_optimum(p: gm.TrinocularProblem) -> float:
    """HiGHS MIP on the option model (an independent exact solver)."""
    pytest.importorskip("highspy")
    from globalmatch.baselines.highs import highs_trinocular

    out = highs_trinocular(p)
    assert out["status"] == "Optimal"
    return out["objective"]


def check_solution(p: gm.TrinocularProblem, res, optimum: float) -> None:
    tol = 1e-6 * max(1.0, abs(optimum))
    assert res.status == "optimal" and res.success and res.gap == 0.0
    assert res.objective == pytest.approx(optimum, abs=tol)
    assert res.objective == pytest.approx(p.value(res.index12, res.index23), abs=1e-9)
    assert res.lower_bound <= optimum + tol and res.root_bound <= optimum + tol
    # Partial matchings, and the triplets are exactly the chained pairs.
    for pairs in (res.pairs12, res.pairs23):
        assert len(set(pairs[:, 0])) == len(pairs) == len(set(pairs[:, 1]))
    c_of_b = dict(res.pairs23.tolist())
    expected = sorted((a, b, c_of_b[b]) for a, b in res.pairs12.tolist() if b in c_of_b)
    assert sorted(map(tuple, res.triplets.tolist())) == expected


# --------------------------------------------------------------------------------------------
# the solver


def test_chain_pairs_lists_every_chain(rng):
    for _ in range(20):
        n = tuple(int(v) for v in rng.integers(0, 7, 3))
        r12, c12 = np.nonzero(rng.random((n[0], n[1])) < 0.5)
        r23, c23 = np.nonzero(rng.random((n[1], n[2])) < 0.5)
        e, f = chain_pairs((r12, c12), (r23, c23), shape=n)
        expected = [(i, j) for i in range(len(r12)) for j in range(len(r23)) if c12[i] == r23[j]]
        assert list(zip(e.tolist(), f.tolist())) == expected


def test_value_equals_the_quadratic_form(rng):
    p = random_problem(rng, n=(6, 7, 5))
    q = p.to_quadratic()
    m1 = len(p.cost12)
    for _ in range(30):
        x = matchings(*p.pairs12)
        y = matchings(*p.pairs23)
        xs, ys = x[rng.integers(len(x))], y[rng.integers(len(y))]
        z = np.zeros(q.n_vars)
        z[xs] = 1.0
        z[[m1 + f for f in ys]] = 1.0
        assert p.value(xs, ys) == pytest.approx(q.value(z), abs=1e-12)


@pytest.mark.parametrize("trial", range(25))
def test_brute_force_on_tiny_instances(trial):
    rng = np.random.default_rng(trial)
    n = tuple(int(v) for v in rng.integers(1, 5, 3))
    p = random_problem(rng, n=n, density=0.5)
    if len(p.cost12) > 9 or len(p.cost23) > 9:
        pytest.skip("too many pairs to enumerate")
    check_solution(p, gm.solve_trinocular(p), brute_force(p))


@pytest.mark.parametrize("trial", range(12))
def test_against_highs_mip(trial):
    """Instances with enough conflict that the three-index LP is often fractional, so the
    search has to branch; HiGHS proves the optimum independently."""
    rng = np.random.default_rng(100 + trial)
    n = tuple(int(v) for v in rng.integers(8, 22, 3))
    p = random_problem(rng, n=n, density=float(rng.uniform(0.15, 0.45)))
    check_solution(p, gm.solve_trinocular(p), highs_optimum(p))


def test_some_instances_need_branching():
    """The HiGHS comparison above is not only on instances that close at the root."""
    nodes = []
    for trial in range(12):
        rng = np.random.default_rng(100 + trial)
        n = tuple(int(v) for v in rng.integers(8, 22, 3))
        p = random_problem(rng, n=n, density=float(rng.uniform(0.15, 0.45)))
        nodes.append(gm.solve_trinocular(p).nodes)
    assert max(nodes) > 1


def test_agrees_with_the_generic_quadratic_solver(rng):
    for _ in range(5):
        p = random_problem(rng, n=(4, 5, 4), density=0.45)
        generic = gm.solve_quadratic(p.to_quadratic(), structured=False)
        assert generic.status == "optimal" and "trinocular" not in generic.message
        res = gm.solve_trinocular(p)
        assert res.objective == pytest.approx(generic.objective, abs=1e-6)


def test_solve_quadratic_recognises_the_chained_structure(rng):
    from globalmatch.solvers.trinocular import as_trinocular

    p = random_problem(rng, n=(7, 6, 8))
    q = p.to_quadratic()
    # Round trip: the same problem, up to the order of the triplets.
    back = as_trinocular(q)
    assert back is not None and back.shape == p.shape
    assert np.allclose(back.cost12, p.cost12) and np.allclose(back.cost23, p.cost23)
    assert sorted(zip(*map(np.ndarray.tolist, back.triplets), back.triplet_cost.round(12))) == (
        sorted(zip(*map(np.ndarray.tolist, p.triplets), p.triplet_cost.round(12)))
    )
    res = gm.solve_quadratic(q)
    assert "trinocular" in res.message and res.status == "optimal"
    ref = gm.solve_trinocular(p)
    assert res.objective == pytest.approx(ref.objective, abs=1e-9)
    assert res.objective == pytest.approx(q.value(res.x), abs=1e-9)
    assert np.array_equal(res.blocks[0], ref.pairs12) and np.array_equal(res.blocks[1], ref.pairs23)
    # Diagonal entries of Q join the linear costs (q_v^2 = q_v at a vertex).

    d = rng.uniform(-1, 1, q.n_vars)
    q2 = gm.QuadraticProblem(q.blocks, q.Q + sp.diags(d), c=q.c)
    res2 = gm.solve_quadratic(q2)
    assert "trinocular" in res2.message
    generic = gm.solve_quadratic(q2, structured=False)  # the general search, to the end
    assert generic.status == "optimal" and generic.solved_by == "bnb"
    assert res2.objective == pytest.approx(generic.objective, abs=1e-6)


def test_other_structures_are_not_taken_for_chains(rng):
    from globalmatch.solvers.trinocular import as_trinocular

    p = random_problem(rng, n=(5, 5, 5))
    q = p.to_quadratic()
    blocks = q.blocks
    m1 = blocks[0].nnz

    # A coupling inside block 0, or between pairs through different middle points.
    inside = sp.coo_matrix(([1.0, 1.0], ([0, 1], [1, 0])), shape=q.Q.shape)
    assert as_trinocular(gm.QuadraticProblem(blocks, q.Q + inside, c=q.c)) is None
    c12, r23 = p.pairs12[1], p.pairs23[0]
    e, f = 0, int(np.flatnonzero(r23 != c12[0])[0])
    across = sp.coo_matrix(([1.0, 1.0], ([e, m1 + f], [m1 + f, e])), shape=q.Q.shape)
    assert as_trinocular(gm.QuadraticProblem(blocks, q.Q + across, c=q.c)) is None
    # Blocks that are not free, or do not chain.
    k_blocks = (gm.Block(blocks[0].shape, blocks[0].rows, blocks[0].cols, constraint="k", k=1),
                blocks[1])  # fmt: skip
    assert as_trinocular(gm.QuadraticProblem(k_blocks, q.Q, c=q.c)) is None
    assert as_trinocular(gm.QuadraticProblem((blocks[0],), q.Q[:m1, :m1], c=q.c[:m1])) is None


def test_limits_return_the_incumbent_with_a_bound():
    rng = np.random.default_rng(7)
    p = random_problem(rng, n=(25, 25, 25), density=0.4)
    full = gm.solve_trinocular(p)
    assert full.status == "optimal"
    limited = gm.solve_trinocular(p, node_limit=1)
    assert limited.lower_bound <= full.objective + 1e-9 <= limited.objective + 2e-9
    assert full.nodes > 1  # the instance needs branching, so one node cannot prove it
    assert limited.status == "node_limit" and not limited.success and limited.gap > 0
    assert "node limit" in limited.message
    timed = gm.solve_trinocular(p, time_limit=1e-9)
    # The limit has passed at the first check, and the root alone cannot close the gap.
    assert timed.status == "time_limit" and not timed.success and timed.gap > 0
    assert timed.lower_bound <= full.objective + 1e-9 <= timed.objective + 2e-9


def test_same_input_same_output(rng):
    p = random_problem(rng, n=(15, 15, 15))
    a, b = gm.solve_trinocular(p), gm.solve_trinocular(p)
    assert a.objective == b.objective
    assert np.array_equal(a.index12, b.index12) and np.array_equal(a.index23, b.index23)


def test_empty_and_uncoupled():
    empty = gm.TrinocularProblem((0, 0, 0), ([], []), [], ([], []), [])
    res = gm.solve_trinocular(empty)
    assert (res.status, res.objective, res.triplets.shape) == ("optimal", 0.0, (0, 3))
    # No triplets: the two pairwise optima.
    rng = np.random.default_rng(3)
    p = random_problem(rng, n=(8, 9, 7))
    bare = gm.TrinocularProblem(p.shape, p.pairs12, p.cost12, p.pairs23, p.cost23)
    p12, p23 = pairwise_matches(bare)
    res = gm.solve_trinocular(bare)
    assert np.array_equal(res.pairs12, p12) and np.array_equal(res.pairs23, p23)


# --------------------------------------------------------------------------------------------
# errors


def base_args():
    return dict(
        shape=(2, 2, 2),
        pairs12=([0, 1], [0, 1]),
        cost12=[-1.0, -1.0],
        pairs23=([0, 1], [1, 0]),
        cost23=[-1.0, -1.0],
        triplets=([0, 1], [0, 1]),
        triplet_cost=[0.5, -0.5],
    )


@pytest.mark.parametrize(
    "change, exc, words",
    [
        ({"shape": (2, 2)}, ValueError, "`shape` must be (n1, n2, n3)"),
        ({"shape": 3}, TypeError, "`shape`"),
        ({"pairs12": ([0, 2], [0, 1])}, ValueError, "pairs12 rows"),
        ({"pairs12": ([0, 0], [1, 1])}, ValueError, "`pairs12` must be unique pairs"),
        ({"cost12": [-1.0]}, ValueError, "`cost12` must have one value per entry of `pairs12`"),
        ({"cost23": [np.nan, 0.0]}, ValueError, "`cost23` must be finite"),
        ({"cost12": ["a", "b"]}, TypeError, "`cost12`"),
        ({"triplets": ([0, 1], [1, 0])}, ValueError, "must chain pairs through the same point"),
        ({"triplets": ([0, 0], [0, 0])}, ValueError, "`triplets` must be unique pairs"),
        ({"triplets": ([0, 5], [0, 1])}, ValueError, "triplets rows"),
        ({"triplet_cost": [0.5]}, ValueError, "`triplet_cost` must have one value"),
        ({"triplet_cost": [np.inf, 0.0]}, ValueError, "`triplet_cost` must be finite"),
    ],
)
def test_bad_problems_name_the_argument(change, exc, words):
    args = base_args() | change
    with pytest.raises(exc, match=None) as info:
        gm.TrinocularProblem(**args)
    assert words in str(info.value)


def test_bad_solver_options():
    p = gm.TrinocularProblem(**base_args())
    with pytest.raises(TypeError, match="`problem` must be a TrinocularProblem"):
        gm.solve_trinocular(p.to_quadratic())
    with pytest.raises(ValueError, match="time_limit"):
        gm.solve_trinocular(p, time_limit=-1)
    with pytest.raises(ValueError, match="node_limit"):
        gm.solve_trinocular(p, node_limit=0)
    with pytest.raises(ValueError, match="tol"):
        gm.solve_trinocular(p, tol=0.0)


def test_inputs_are_not_modified():
    args = base_args()
    cost = np.array([-1.0, -1.0])
    args["cost12"] = cost
    p = gm.TrinocularProblem(**args)
    gm.solve_trinocular(p)
    assert cost.tolist() == [-1.0, -1.0] and not p.cost12.flags.writeable


# --------------------------------------------------------------------------------------------
# the pipeline


def synthetic_views(rng, n=60, outliers=20, noise=0.2):
    """Random 3-D points seen by three cameras, with pixel noise and unmatched points."""
    X = np.c_[rng.uniform(-1, 1, (n, 2)), rng.uniform(4, 6, n), np.ones(n)]
    K = np.array([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]])
    cams = [K @ np.c_[np.eye(3), t] for t in ([0, 0, 0], [-0.5, 0.05, 0], [-0.2, -0.45, 0.1])]
    views, truth = [], []
    for P in cams:
        x = X @ P.T
        pts = x[:, :2] / x[:, 2:] + rng.normal(0, noise, (n, 2))
        junk = rng.uniform([0, 0], [640, 480], (outliers, 2))
        order = rng.permutation(n + outliers)
        allpts = np.vstack([pts, junk])[order]
        views.append(allpts)
        inverse = np.argsort(order)
        truth.append(inverse[:n])  # index of 3-D point t in this view
    return cams, views, np.stack(truth, axis=1)


def test_synthetic_views_geometry_only(rng):
    cams, views, truth = synthetic_views(rng)
    m = match_trinocular(cameras=cams, points=views, max_distance=1.5)
    assert m.result.status == "optimal"
    true = set(map(tuple, truth.tolist()))
    found = set(map(tuple, m.triplets.tolist()))
    assert len(found & true) >= 0.9 * len(true)
    assert len(found - true) <= 0.1 * len(found)
    assert np.array_equal(m.pairs13, m.triplets[:, [0, 2]])


def test_fundamentals_give_the_same_problem(rng):
    from globalmatch.images.support import fundamental_from_projections as ffp

    cams, views, _ = synthetic_views(rng, n=30)
    a = trinocular_problem(views, cameras=cams)
    fs = (ffp(cams[0], cams[1]), ffp(cams[1], cams[2]), ffp(cams[0], cams[2]))
    b = trinocular_problem(views, fundamentals=fs)
    assert np.allclose(a.cost12, b.cost12) and np.allclose(a.triplet_cost, b.triplet_cost)


def test_pipeline_errors(rng):
    cams, views, _ = synthetic_views(rng, n=10)
    with pytest.raises(ValueError, match="exactly one of `cameras`"):
        trinocular_problem(views)
    with pytest.raises(ValueError, match="`cameras` must hold 3"):
        trinocular_problem(views, cameras=cams[:2])
    with pytest.raises(ValueError, match="cameras\\[1\\]"):
        trinocular_problem(views, cameras=[cams[0], np.zeros((3, 4)), cams[2]])
    with pytest.raises(ValueError, match="`points` must be a sequence of 3"):
        trinocular_problem(views[:2], cameras=cams)
    with pytest.raises(ValueError, match="max_distance"):
        trinocular_problem(views, cameras=cams, max_distance=0)
    with pytest.raises(ValueError, match="`patch_size` must be odd"):
        trinocular_problem(views, cameras=cams, patch_size=4)
    with pytest.raises(ValueError, match="give `images`"):
        match_trinocular(cameras=cams)


# --------------------------------------------------------------------------------------------
# real data: Oxford VGG Merton College I (3 views, cameras, 241 tracks seen in all three)


@pytest.fixture(scope="module")
def merton(data_dir):
    from globalmatch.io import read_vgg_views

    root = data_dir / "vgg_merton_college1"
    if not root.is_dir():
        pytest.skip("no Merton College data")
    return read_vgg_views(root)


def precision(pairs, truth) -> float:
    truth = set(map(tuple, truth.tolist()))
    return sum(tuple(p) in truth for p in pairs.tolist()) / max(1, len(pairs))


def test_merton_trinocular_beats_pairwise(merton):
    import imageio.v3 as iio

    images = [iio.imread(p) for p in merton.images]
    m = match_trinocular(images, cameras=merton.cameras, points=merton.points)
    assert m.result.status == "optimal"
    p12, p23 = pairwise_matches(m.problem)
    g12, g23 = merton.true_pairs(0, 1), merton.true_pairs(1, 2)
    # The third view removes wrong pairs in both view pairs (measured: 0.908 vs 0.894 and
    # 0.942 vs 0.913 precision), at no loss of correct matches.
    assert precision(m.pairs12, g12) > precision(p12, g12)
    assert precision(m.pairs23, g23) > precision(p23, g23) + 0.01
    correct = lambda pairs, g: round(precision(pairs, g) * len(pairs))  # noqa: E731
    assert correct(m.pairs12, g12) >= correct(p12, g12)
    assert correct(m.pairs23, g23) >= correct(p23, g23)
    tracks3 = set(map(tuple, merton.tracks[(merton.tracks >= 0).all(1)].tolist()))
    found = sum(tuple(t) in tracks3 for t in m.triplets.tolist())
    assert found >= 0.95 * len(tracks3)


def test_merton_generic_solver_is_weaker(merton):
    """The Gilmore-Lawler root bound of the generic solver is far below the optimum that
    the Lagrangian bound proves (why the trinocular solver exists)."""
    p = trinocular_problem(merton.points, cameras=merton.cameras, max_distance=1.0)
    res = gm.solve_trinocular(p)
    assert res.status == "optimal" and res.root_bound >= res.objective - 1e-3
    generic = gm.solve_quadratic(p.to_quadratic(), method="frank_wolfe", n_starts=1, max_iter=20)
    assert generic.lower_bound < res.objective - 0.05 * abs(res.objective)
    assert generic.objective >= res.objective - 1e-6


def test_cli_trinocular(merton, tmp_path):
    d = merton.images[0].parents[1]
    out = tmp_path / "t.csv"
    cmd = [sys.executable, "-m", "globalmatch.cli", "trinocular"]
    cmd += [str(p) for p in merton.images]
    cmd += ["--cameras", *[str(d / "2D" / f"{n}.P") for n in merton.names]]
    cmd += ["--points", *[str(d / "2D" / f"{n}.corners") for n in merton.names]]
    cmd += ["--out", str(out), "--json"]
    run = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["status"] == "optimal" and summary["features"] == [643, 669, 515]
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table.shape == (summary["triplets"], 9)
    a, b = table[:, 0].astype(int), table[:, 1].astype(int)
    assert np.allclose(table[:, 3:5], merton.points[0][a])
    assert np.allclose(table[:, 5:7], merton.points[1][b])
    # Bad input: one error line, exit code 2.
    corners = str(d / "2D" / "001.corners")
    bad = [*cmd[:7], "--cameras", corners, corners, corners]
    run = subprocess.run(bad, capture_output=True, text=True, check=False)
    assert run.returncode == 2 and "--cameras[0]" in run.stderr and "3 x 4" in run.stderr
    bad = [*cmd[:7], "--cameras", str(out), str(out), str(out)]
    run = subprocess.run(bad, capture_output=True, text=True, check=False)
    assert run.returncode == 2 and "not a matrix of numbers" in run.stderr


def test_plot_trinocular(merton, tmp_path):
    pytest.importorskip("matplotlib")
    from globalmatch.plotting import plot_trinocular

    images = [np.zeros((768, 1024))] * 3
    t = merton.tracks[(merton.tracks >= 0).all(1)][:20]
    fig = plot_trinocular(images, merton.points, t, correct=np.arange(20) % 2 == 0,
                          path=tmp_path / "t.png")  # fmt: skip
    assert (tmp_path / "t.png").stat().st_size > 0
    assert len(fig.axes[0].collections) == 2
    with pytest.raises(ValueError, match="three views"):
        plot_trinocular(images[:2], merton.points[:2], t)


def test_read_vgg_views_errors(tmp_path):
    from globalmatch.io import read_vgg_views

    with pytest.raises(ValueError, match=r"no 2D/\*\.corners"):
        read_vgg_views(tmp_path)
    (tmp_path / "2D").mkdir()
    (tmp_path / "2D" / "001.corners").write_text("1 2\n3 4\n")
    with pytest.raises(ValueError, match="missing camera file"):
        read_vgg_views(tmp_path)
    (tmp_path / "2D" / "001.P").write_text("1 0 0 0\n0 1 x 0\n0 0 1 0\n")
    with pytest.raises(ValueError, match=r"001\.P: not a matrix of numbers"):
        read_vgg_views(tmp_path)
    (tmp_path / "2D" / "001.P").write_text("1 0 0 0\n0 1 0 0\n0 0 1 0\n")
    (tmp_path / "2D" / "nview-corners").write_text("0\n5\n")
    with pytest.raises(ValueError, match="nview-corners:2: index 5 is out of range"):
        read_vgg_views(tmp_path)


def test_problem_files_round_trip(rng, tmp_path):
    p = random_problem(rng, n=(6, 5, 7))
    p.save(tmp_path / "t.npz")
    q = gm.TrinocularProblem.load(tmp_path / "t.npz")
    assert q.shape == p.shape
    for a, b in zip((*p.pairs12, *p.pairs23, *p.triplets), (*q.pairs12, *q.pairs23, *q.triplets)):
        assert np.array_equal(a, b)
    assert np.array_equal(p.triplet_cost, q.triplet_cost) and np.array_equal(p.cost12, q.cost12)
    assert gm.solve_trinocular(q).objective == gm.solve_trinocular(p).objective
    # A quadratic problem file is not a trinocular one, and the other way round.
    p.to_quadratic().save(tmp_path / "q.npz")
    with pytest.raises(ValueError, match="not this kind of problem file"):
        gm.TrinocularProblem.load(tmp_path / "q.npz")
    with pytest.raises(ValueError, match="not this kind of problem file"):
        gm.QuadraticProblem.load(tmp_path / "t.npz")
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(ValueError, match="not a globalmatch problem file"):
        gm.TrinocularProblem.load(tmp_path / "junk.npz")
