//! Many independent assignment problems in one call, solved in parallel (rayon).
//!
//! Typical use: the 16 or 512 sign-combination LPs of a registration problem, or RANSAC-like
//! trials, which share one support and differ only in their costs. Each problem is solved by
//! the same sequential [`solve`](super::solve) as a single call, so the results are identical
//! to solving them one by one, whatever the number of threads. Each assignment comes with the
//! seconds its own solve took (on its worker thread), not the batch's.

use std::time::Instant;

use rayon::prelude::*;

use super::{solve, Assignment, Options};
use crate::error::{Error, Result};
use crate::graph::{CostGraph, CsrCost, Index};

fn with_problem(b: usize, err: Error) -> Error {
    match err {
        Error::InvalidInput { arg, message } => Error::InvalidInput {
            arg,
            message: format!("of problem {b} {message}"),
        },
        other => other,
    }
}

/// Runs `f` on a pool of `n_threads` threads (`None`: rayon's global pool, one per CPU).
fn in_pool<T: Send>(n_threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T> {
    match n_threads {
        None => Ok(f()),
        Some(0) => Err(Error::invalid("n_threads", "must be >= 1 or None, got 0")),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| {
                    Error::invalid("n_threads", format!("could not start {n} threads: {e}"))
                })?;
            Ok(pool.install(f))
        }
    }
}

/// `f()`, with the seconds it took.
fn timed<T>(f: impl FnOnce() -> Result<T>) -> Result<(T, f64)> {
    let tic = Instant::now();
    let value = f()?;
    Ok((value, tic.elapsed().as_secs_f64()))
}

/// First error by problem index (deterministic), else all results in order.
fn collect<T>(results: Vec<Result<T>>) -> Result<Vec<T>> {
    let mut out = Vec::with_capacity(results.len());
    for (b, r) in results.into_iter().enumerate() {
        out.push(r.map_err(|e| with_problem(b, e))?);
    }
    Ok(out)
}

/// Solves `n_problems` problems that share the support of `pattern` and differ in their costs.
///
/// `costs` holds `n_problems` cost vectors one after the other, each of `pattern.nnz()` values
/// in the storage order of `pattern` (whose own values are ignored). Problem `b` is exactly
/// `solve(&pattern.with_values(&costs[b * nnz..(b + 1) * nnz]), options)`, returned with the
/// seconds that solve took.
///
/// # Errors
/// [`Error::InvalidInput`] when `costs` has the wrong length, a cost is not finite (the message
/// names the problem), or `n_threads == Some(0)`; otherwise the error of the first failing
/// problem (all problems share the support, so an infeasible `k` fails every one of them).
pub fn solve_batch<I: Index + 'static>(
    pattern: &CsrCost<'_, I>,
    costs: &[f64],
    n_problems: usize,
    options: &Options,
    n_threads: Option<usize>,
) -> Result<Vec<(Assignment, f64)>>
where
    [I]: ToOwned<Owned = Vec<I>>,
{
    let nnz = pattern.nnz();
    if n_problems.checked_mul(nnz) != Some(costs.len()) {
        return Err(Error::invalid(
            "costs",
            format!(
                "has {} values, expected {n_problems} problems x {nnz} support pairs",
                costs.len()
            ),
        ));
    }
    let results = in_pool(n_threads, || {
        (0..n_problems)
            .into_par_iter()
            .map(|b| {
                timed(|| {
                    let g = pattern.with_values(&costs[b * nnz..(b + 1) * nnz])?;
                    solve(&g, options)
                })
            })
            .collect::<Vec<_>>()
    })?;
    collect(results)
}

/// Solves independent problems given as separate graphs (supports may differ), in parallel;
/// each assignment with the seconds its solve took.
///
/// # Errors
/// As [`solve_batch`].
pub fn solve_many<G: CostGraph>(
    graphs: &[G],
    options: &Options,
    n_threads: Option<usize>,
) -> Result<Vec<(Assignment, f64)>> {
    let results = in_pool(n_threads, || {
        graphs
            .par_iter()
            .map(|g| timed(|| solve(g, options)))
            .collect::<Vec<_>>()
    })?;
    collect(results)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assign::Constraint;

    #[test]
    fn batch_equals_one_by_one() {
        // 3 x 4 support, 5 cost vectors with ties and negatives.
        let pairs = [(0, 0), (0, 2), (1, 1), (1, 2), (1, 3), (2, 0), (2, 3)];
        let trip: Vec<_> = pairs.iter().map(|&(i, j)| (i, j, 0.0)).collect();
        let pattern = CsrCost::from_triplets(3, 4, &trip).unwrap();
        let mut costs = Vec::new();
        for b in 0..5 {
            for e in 0..pairs.len() {
                costs.push(((b * 7 + e * 3) % 5) as f64 - 2.0);
            }
        }
        for constraint in [
            Constraint::Exact(Some(2)),
            Constraint::Rows,
            Constraint::Free,
        ] {
            let opts = Options {
                constraint,
                ..Options::default()
            };
            for threads in [None, Some(1), Some(2)] {
                let got = solve_batch(&pattern, &costs, 5, &opts, threads).unwrap();
                for (b, (a, seconds)) in got.iter().enumerate() {
                    let g = pattern.with_values(&costs[b * 7..(b + 1) * 7]).unwrap();
                    assert_eq!(a, &solve(&g, &opts).unwrap());
                    assert!(seconds.is_finite() && *seconds >= 0.0, "{seconds}");
                }
            }
        }
    }

    #[test]
    fn errors_name_the_problem() {
        let pattern = CsrCost::from_triplets(1, 1, &[(0, 0, 0.0)]).unwrap();
        let opts = Options::default();
        let err = solve_batch(&pattern, &[1.0, f64::NAN], 2, &opts, None).unwrap_err();
        assert!(err.to_string().contains("of problem 1"), "{err}");
        let err = solve_batch(&pattern, &[1.0], 2, &opts, None).unwrap_err();
        assert!(err.to_string().contains("2 problems x 1"), "{err}");
        let err = solve_batch(&pattern, &[1.0], 1, &opts, Some(0)).unwrap_err();
        assert!(err.to_string().contains("n_threads"), "{err}");
    }

    #[test]
    fn many_graphs() {
        let g1 = CsrCost::from_triplets(2, 2, &[(0, 0, 1.0), (1, 1, 1.0), (0, 1, 0.0)]).unwrap();
        let g2 = CsrCost::from_triplets(2, 2, &[(0, 1, 3.0), (1, 0, 1.0)]).unwrap();
        let opts = Options::default();
        let got = solve_many(&[g1.clone(), g2.clone()], &opts, Some(2)).unwrap();
        assert_eq!(got[0].0, solve(&g1, &opts).unwrap());
        assert_eq!(got[1].0, solve(&g2, &opts).unwrap());
    }
}
