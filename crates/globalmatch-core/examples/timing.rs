//! Quick timing of the assignment solver on a seeded dense uniform instance, through the
//! dense and the sparse layout, with and without the cost curve. Not a benchmark (see
//! `benchmarks/` for the comparison with peers).
//!
//! `cargo run --release --example timing -- 1000 600`
use std::time::Instant;

use globalmatch_core::assign::{solve, Constraint, Options};
use globalmatch_core::graph::{CsrCost, DenseCost};

fn main() -> Result<(), globalmatch_core::Error> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let n = args.first().copied().unwrap_or(1000);
    let k = args.get(1).copied().unwrap_or(n);
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let vals: Vec<f64> = (0..n * n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % 1_000_000) as f64 / 1e6
        })
        .collect();
    let dense = DenseCost::new(n, n, &vals)?;
    let trip: Vec<(usize, usize, f64)> = (0..n * n).map(|e| (e / n, e % n, vals[e])).collect();
    let sparse = CsrCost::from_triplets(n, n, &trip)?;
    for curve in [false, true] {
        let opts = Options {
            constraint: Constraint::Exact(Some(k)),
            curve,
            ..Options::default()
        };
        let t = Instant::now();
        let a = solve(&dense, &opts)?;
        let secs = t.elapsed().as_secs_f64();
        println!(
            "dense  n={n} k={k} curve={curve}: {secs:.4}s cost {:.6}",
            a.cost
        );
        let t = Instant::now();
        let b = solve(&sparse, &opts)?;
        let secs = t.elapsed().as_secs_f64();
        println!(
            "sparse n={n} k={k} curve={curve}: {secs:.4}s cost {:.6}",
            b.cost
        );
    }
    Ok(())
}
