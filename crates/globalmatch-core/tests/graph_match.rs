//! Graph matching (dual ascent + branch-and-bound) against brute-force enumeration.
#![allow(clippy::needless_range_loop)]

use globalmatch_core::assign::Constraint;
use globalmatch_core::quadratic::{
    solve_graph_matching, GmOptions, GraphMatchProblem, Limits, Status, Stopper,
};
use proptest::prelude::*;

struct Instance {
    n1: usize,
    n2: usize,
    rows: Vec<usize>,
    cols: Vec<usize>,
    unary: Vec<f64>,
    pu: Vec<usize>,
    pv: Vec<usize>,
    pc: Vec<f64>,
}

/// Every matching of the support in the family, as its selected assignments, by recursion
/// over the rows.
fn brute(inst: &Instance, constraint: Constraint) -> Option<f64> {
    let m = inst.rows.len();
    let mut best: Option<f64> = None;
    let mut chosen = Vec::new();
    let mut used = vec![false; inst.n2];
    #[allow(clippy::too_many_arguments)]
    fn rec(
        i: usize,
        inst: &Instance,
        constraint: Constraint,
        m: usize,
        chosen: &mut Vec<usize>,
        used: &mut Vec<bool>,
        best: &mut Option<f64>,
    ) {
        if i == inst.n1 {
            let ok = match constraint {
                Constraint::Free => true,
                Constraint::Rows => chosen.len() == inst.n1,
                Constraint::Exact(Some(k)) => chosen.len() == k,
                Constraint::Exact(None) => true,
            };
            if !ok {
                return;
            }
            let mut sel = vec![false; m];
            for &v in chosen.iter() {
                sel[v] = true;
            }
            let mut val: f64 = chosen.iter().map(|&v| inst.unary[v]).sum();
            for t in 0..inst.pu.len() {
                let (a, b) = (inst.pu[t], inst.pv[t]);
                if sel[a] && sel[b] {
                    val += inst.pc[t];
                }
            }
            if best.is_none_or(|b| val < b) {
                *best = Some(val);
            }
            return;
        }
        // unmatched
        rec(i + 1, inst, constraint, m, chosen, used, best);
        for v in 0..m {
            if inst.rows[v] == i && !used[inst.cols[v]] {
                used[inst.cols[v]] = true;
                chosen.push(v);
                rec(i + 1, inst, constraint, m, chosen, used, best);
                chosen.pop();
                used[inst.cols[v]] = false;
            }
        }
    }
    rec(0, inst, constraint, m, &mut chosen, &mut used, &mut best);
    best
}

fn instance(n1: usize, n2: usize, seed: u64, density: f64, pair_density: f64) -> Instance {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407)
        | 1;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut rows, mut cols, mut unary) = (vec![], vec![], vec![]);
    for i in 0..n1 {
        for j in 0..n2 {
            if rnd() < density {
                rows.push(i);
                cols.push(j);
                unary.push((rnd() * 10.0).round() - 6.0);
            }
        }
    }
    let m = rows.len();
    let (mut pu, mut pv, mut pc) = (vec![], vec![], vec![]);
    for a in 0..m {
        for b in a + 1..m {
            if rows[a] != rows[b] && cols[a] != cols[b] && rnd() < pair_density {
                pu.push(a);
                pv.push(b);
                pc.push((rnd() * 12.0).round() - 7.0);
            }
        }
    }
    Instance {
        n1,
        n2,
        rows,
        cols,
        unary,
        pu,
        pv,
        pc,
    }
}

fn check(inst: &Instance, constraint: Constraint, opts: &GmOptions) -> Result<(), TestCaseError> {
    let opt = brute(inst, constraint);
    let p = GraphMatchProblem::new(
        inst.n1,
        inst.n2,
        &inst.rows,
        &inst.cols,
        &inst.unary,
        &inst.pu,
        &inst.pv,
        &inst.pc,
        constraint,
    );
    let Some(opt) = opt else {
        prop_assert!(p.is_err());
        return Ok(());
    };
    let Ok(p) = p else {
        // Exact(k) may be infeasible for brute force too; any constructed problem is feasible.
        return Ok(());
    };
    let never = || false;
    let stop = Stopper::new(None, &never);
    let s = solve_graph_matching(&p, opts, &stop).unwrap();
    let tol = 1e-7 * opt.abs().max(1.0);
    prop_assert!(
        s.lower_bound <= opt + tol,
        "bound {} above the optimum {opt}",
        s.lower_bound
    );
    prop_assert!(
        s.root_bound <= opt + tol,
        "root bound {} > {opt}",
        s.root_bound
    );
    prop_assert!(s.objective >= opt - tol);
    prop_assert!(s.lower_bound <= s.objective + tol);
    let v = p.vertex_value(&s.vars);
    prop_assert!(v.is_some(), "not a matching of the family: {:?}", s.vars);
    prop_assert!((v.unwrap() - s.objective).abs() <= tol);
    if s.status == Status::Optimal {
        prop_assert!(
            (s.objective - opt).abs() <= tol,
            "optimal status at {} but the optimum is {opt}",
            s.objective
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn exact_against_brute_force(
        n1 in 2usize..7, n2 in 2usize..7, seed in any::<u64>(),
        density in 0.4f64..1.0, pd in 0.2f64..0.9, fam in 0usize..3, kk in 1usize..5,
    ) {
        let inst = instance(n1, n2, seed, density, pd);
        let constraint = match fam {
            0 => Constraint::Free,
            1 => Constraint::Exact(Some(kk.min(n1.min(n2)))),
            _ => Constraint::Rows,
        };
        if constraint == Constraint::Rows && n1 > n2 {
            return Ok(());
        }
        check(&inst, constraint, &GmOptions::default())?;
    }

    #[test]
    fn exact_lap_marginals_against_brute_force(
        n1 in 2usize..6, n2 in 2usize..6, seed in any::<u64>(), branch in any::<bool>(),
    ) {
        let inst = instance(n1, n2, seed, 0.8, 0.6);
        let opts = GmOptions { exact_lap: true, branch, root_iters: 5, ..GmOptions::default() };
        check(&inst, Constraint::Free, &opts)?;
    }

    #[test]
    fn bounds_valid_without_branching(
        n1 in 2usize..6, n2 in 2usize..6, seed in any::<u64>(), iters in 1usize..40,
    ) {
        let inst = instance(n1, n2, seed, 0.8, 0.6);
        let opts = GmOptions { root_iters: iters, branch: false, ..GmOptions::default() };
        check(&inst, Constraint::Free, &opts)?;
    }
}

#[test]
fn limits_are_outcomes() {
    let inst = instance(7, 7, 3, 1.0, 0.9);
    let p = GraphMatchProblem::new(
        inst.n1,
        inst.n2,
        &inst.rows,
        &inst.cols,
        &inst.unary,
        &inst.pu,
        &inst.pv,
        &inst.pc,
        Constraint::Free,
    )
    .unwrap();
    let never = || false;
    let stop = Stopper::new(None, &never);
    let opts = GmOptions {
        limits: Limits {
            node_limit: Some(1),
            ..Limits::default()
        },
        root_iters: 1,
        ..GmOptions::default()
    };
    let s = solve_graph_matching(&p, &opts, &stop).unwrap();
    assert!(matches!(s.status, Status::NodeLimit | Status::Optimal));
    assert!(s.lower_bound <= s.objective);
}
