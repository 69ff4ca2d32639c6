//! The dense QAP solver on a QAPLIB instance:
//! `cargo run --release --example qap_dense -- path.dat [time_limit] [root_sg] [node_sg]
//! [node_rounds] [ascent_depth]`.

use globalmatch_core::quadratic::{solve_qap, Limits, QapOptions, Stopper};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let text = std::fs::read_to_string(&args[1])?;
    let nums: Vec<f64> = text
        .split_whitespace()
        .map(str::parse)
        .collect::<std::result::Result<_, _>>()?;
    let n = nums[0] as usize;
    let (a, b) = (&nums[1..1 + n * n], &nums[1 + n * n..1 + 2 * n * n]);
    let arg = |i: usize| args.get(i).map(|s| s.parse::<f64>()).transpose();
    let limit = arg(2)?.unwrap_or(10.0);
    let d = QapOptions::default();
    let opts = QapOptions {
        limits: Limits {
            time_limit: Some(limit),
            ..Limits::default()
        },
        root_subgradient: arg(3)?.map_or(d.root_subgradient, |x| x as usize),
        node_subgradient: arg(4)?.map_or(d.node_subgradient, |x| x as usize),
        node_rounds: arg(5)?.map_or(d.node_rounds, |x| x as usize),
        ascent_depth: arg(6)?.map(|x| x as usize).or(d.ascent_depth),
        ..d
    };
    let never = || false;
    let stop = Stopper::new(Some(limit), &never);
    let s = solve_qap(n, a, b, &opts, &stop)?;
    println!(
        "{} n={n} obj={} lb={} root={:.2} status={:?} nodes={} {:.2}s",
        args[1], s.objective, s.lower_bound, s.root_bound, s.status, s.nodes, s.seconds
    );
    Ok(())
}
