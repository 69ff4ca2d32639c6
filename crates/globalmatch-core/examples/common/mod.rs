//! Shared by the QAPLIB examples.

use globalmatch_core::quadratic::QuadraticProblem;

/// Reads a QAPLIB `.dat` file (`n`, then `A` and `B` row-major): `n` and the QAP.
pub fn read_qaplib(path: &str) -> Result<(usize, QuadraticProblem), Box<dyn std::error::Error>> {
    let tok: Vec<f64> = std::fs::read_to_string(path)?
        .split_whitespace()
        .map(|t| t.parse())
        .collect::<Result<_, _>>()?;
    let n = tok.first().map_or(0, |&x| x as usize);
    if tok.len() < 1 + 2 * n * n {
        return Err(format!("{path}: expected n = {n} and two {n} x {n} matrices").into());
    }
    let (a, b) = tok[1..1 + 2 * n * n].split_at(n * n);
    Ok((n, QuadraticProblem::from_qap(n, a, b)?))
}
