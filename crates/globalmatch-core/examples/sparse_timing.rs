//! Times the sparse assignment paths on a problem read from a raw file (development aid, not
//! a benchmark: see `benchmarks/`). File layout, little-endian: `n_rows, n_cols, m` as i64,
//! then `m` i64 rows (sorted), `m` i64 columns, `m` f64 costs.
//!
//! `cargo run --release --example sparse_timing -- problem.bin rows|free|max|curve|k=N`
use std::time::Instant;

use globalmatch_core::assign::{solve, Constraint, Options};
use globalmatch_core::graph::{CooCsr, CsrCost};

fn read_i64(b: &[u8], at: usize) -> i64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(&b[at..at + 8]);
    i64::from_le_bytes(w)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bytes = std::fs::read(&args[0])?;
    let (n1, n2, m) = (
        read_i64(&bytes, 0) as usize,
        read_i64(&bytes, 8) as usize,
        read_i64(&bytes, 16) as usize,
    );
    let at = |s: usize, e: usize| 24 + 8 * (s * m + e);
    let rows: Vec<i64> = (0..m).map(|e| read_i64(&bytes, at(0, e))).collect();
    let cols: Vec<i64> = (0..m).map(|e| read_i64(&bytes, at(1, e))).collect();
    let vals: Vec<f64> = (0..m)
        .map(|e| f64::from_bits(read_i64(&bytes, at(2, e)) as u64))
        .collect();
    let CooCsr::Borrowed(g) = CsrCost::from_coo(n1, n2, &rows, &cols, &vals)? else {
        return Err("rows must be sorted".into());
    };
    for mode in &args[1..] {
        let (constraint, curve) = match mode.as_str() {
            "rows" => (Constraint::Rows, false),
            "free" => (Constraint::Free, false),
            "freecurve" => (Constraint::Free, true),
            "max" => (Constraint::Exact(None), false),
            "curve" => (Constraint::Exact(None), true),
            other => {
                let k: usize = other.trim_start_matches("k=").parse()?;
                (Constraint::Exact(Some(k)), false)
            }
        };
        let opts = Options {
            constraint,
            curve,
            ..Options::default()
        };
        let t = Instant::now();
        let a = solve(&g, &opts)?;
        println!(
            "{mode}: {:.4}s pairs {} cost {:.6} searches {}",
            t.elapsed().as_secs_f64(),
            a.len(),
            a.cost,
            a.n_searches
        );
    }
    Ok(())
}
