//! Times the Frank-Wolfe heuristic on a QAPLIB instance:
//! `cargo run --release --example fw -- nug30.dat [n_starts] [repeats]`.

use std::time::Instant;

use globalmatch_core::quadratic::{frank_wolfe, heuristic, FwOptions, Stopper};

mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let n_starts: usize = args.get(2).map_or(Ok(1), |s| s.parse())?;
    let repeats: usize = args.get(3).map_or(Ok(5), |s| s.parse())?;
    let t0 = Instant::now();
    let (n, p) = common::read_qaplib(&args[1])?;
    println!("build {:.2} ms", t0.elapsed().as_secs_f64() * 1e3);
    let never = || false;
    let opts = FwOptions {
        n_starts,
        ..FwOptions::default()
    };
    let (mut t_fw, mut t_h) = (f64::INFINITY, f64::INFINITY);
    let mut value = 0.0;
    let mut n_linear = 0;
    for _ in 0..repeats {
        let stop = Stopper::new(None, &never);
        let r = frank_wolfe(&p, &opts, &stop)?;
        t_fw = t_fw.min(stop.elapsed());
        value = r.value;
        n_linear = r.n_linear;
        let stop = Stopper::new(None, &never);
        heuristic(&p, &opts, &stop)?;
        t_h = t_h.min(stop.elapsed());
    }
    println!(
        "n={n} starts {n_starts}: value {value} linear solves {n_linear}; frank_wolfe {:.2} ms, with the root bound {:.2} ms",
        t_fw * 1e3,
        t_h * 1e3
    );
    Ok(())
}
