//! Solves a CMU hotel pair (landmark files of two frames, `x y` per line):
//! `cargo run --release --example hotel -- hotel1.txt hotel91.txt [repeats]`. The quadratic
//! term is the squared change of every pairwise landmark distance (as in
//! `benchmarks/bench_quadratic.py --part hotel`).

use globalmatch_core::assign::Constraint;
use globalmatch_core::quadratic::{branch_and_bound, Block, BnbOptions, QuadraticProblem, Stopper};

fn points(path: &str) -> Result<Vec<(f64, f64)>, Box<dyn std::error::Error>> {
    let text = std::fs::read_to_string(path)?;
    let tok: Vec<f64> = text
        .split_whitespace()
        .map(|t| t.parse())
        .collect::<Result<_, _>>()?;
    Ok(tok.chunks(2).map(|c| (c[0], c[1])).collect())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (a, b) = (points(&args[1])?, points(&args[2])?);
    let repeats: usize = args.get(3).map_or(Ok(1), |s| s.parse())?;
    let n = a.len();
    let dist = |p: &[(f64, f64)], i: usize, j: usize| {
        ((p[i].0 - p[j].0).powi(2) + (p[i].1 - p[j].1).powi(2)).sqrt()
    };
    let mut q = Vec::new();
    for i in 0..n {
        for k in 0..n {
            for j in (0..n).filter(|&j| j != i) {
                for l in (0..n).filter(|&l| l != k) {
                    let d = dist(&a, i, j) - dist(&b, k, l);
                    q.push((i * n + k, j * n + l, d * d));
                }
            }
        }
    }
    let (rows, cols): (Vec<usize>, Vec<usize>) = (0..n * n).map(|v| (v / n, v % n)).unzip();
    let block = Block {
        n_rows: n,
        n_cols: n,
        rows,
        cols,
        constraint: Constraint::Rows,
    };
    let p = QuadraticProblem::new(vec![block], vec![0.0; n * n], &q)?;
    let never = || false;
    let mut best = f64::INFINITY;
    for _ in 0..repeats {
        let stop = Stopper::new(Some(60.0), &never);
        let s = branch_and_bound(&p, &BnbOptions::default(), &stop)?;
        best = best.min(s.seconds);
        println!(
            "obj={} lb={} root={} status={:?} nodes={} {:.3}s",
            s.objective, s.lower_bound, s.root_bound, s.status, s.nodes, s.seconds
        );
    }
    println!("min {best:.3}s");
    Ok(())
}
