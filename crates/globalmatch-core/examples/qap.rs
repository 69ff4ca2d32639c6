//! Solves a QAPLIB instance: `cargo run --release --example qap -- path.dat [time_limit]`.

use globalmatch_core::quadratic::{branch_and_bound, BnbOptions, Limits, Stopper};

mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let limit: f64 = args.get(2).map_or(Ok(10.0), |s| s.parse())?;
    let rounds: usize = args.get(3).map_or(Ok(50), |s| s.parse())?;
    let (n, p) = common::read_qaplib(&args[1])?;
    let never = || false;
    let stop = Stopper::new(Some(limit), &never);
    let s = branch_and_bound(
        &p,
        &BnbOptions {
            limits: Limits {
                time_limit: Some(limit),
                ..Limits::default()
            },
            reformulate: rounds,
            ..BnbOptions::default()
        },
        &stop,
    )?;
    println!(
        "{} n={n} obj={} lb={} root={} status={:?} nodes={} {:.2}s",
        args[1], s.objective, s.lower_bound, s.root_bound, s.status, s.nodes, s.seconds
    );
    Ok(())
}
