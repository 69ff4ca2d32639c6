//! Timing of the dense Jonker-Volgenant path (`curve: false`, every row matched) on seeded
//! uniform costs (integers in 0..1e6, divided by 1e6): median of 5 after a warm-up. Not a
//! benchmark (see `benchmarks/` for the comparison with peers, run in the same process).
//!
//! `cargo run --release --example jv -- 1000 3000`
use std::time::Instant;

use globalmatch_core::assign::{solve, Constraint, Options};
use globalmatch_core::graph::DenseCost;

fn main() -> Result<(), globalmatch_core::Error> {
    let mut sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    if sizes.is_empty() {
        sizes = vec![1000, 3000];
    }
    for n in sizes {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15 ^ n as u64;
        let vals: Vec<f64> = (0..n * n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x % 1_000_000) as f64 / 1e6
            })
            .collect();
        let g = DenseCost::new(n, n, &vals)?;
        let opts = Options {
            constraint: Constraint::Exact(None),
            curve: false,
            ..Options::default()
        };
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..6 {
            let t = Instant::now();
            let a = solve(&g, &opts)?;
            times.push(t.elapsed().as_secs_f64());
            last = Some(a);
        }
        times.remove(0);
        times.sort_by(f64::total_cmp);
        if let Some(a) = last {
            println!(
                "n={n}: median {:.4} s (min {:.4}, max {:.4}), cost {:.6}, {} searches",
                times[2], times[0], times[4], a.cost, a.n_searches
            );
        }
    }
    Ok(())
}
