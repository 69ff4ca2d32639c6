//! The checks the assignment solvers share: costs small enough for exact potentials and
//! prices ([`HEADROOM`], [`check_magnitude`]), and the errors for a support that cannot hold
//! the pairs asked for.

use crate::error::{Error, Result};

/// Costs whose magnitude times this factor (times the number of pairs) could overflow the
/// potentials (or prices), which add up to about twice the cost of a matching.
pub(super) const HEADROOM: f64 = 8.0;

/// [`Error::InvalidInput`] (`cost`) when costs of largest magnitude `max_abs` are too large
/// for the potentials of a run of `size` pairs (or hub copies) to stay exact.
pub(super) fn check_magnitude(max_abs: f64, size: usize) -> Result<()> {
    let limit = f64::MAX / (HEADROOM * (size as f64 + 1.0));
    if max_abs > limit {
        return Err(Error::invalid(
            "cost",
            format!(
                "values are too large for exact arithmetic: max |c| = {max_abs:e}, at most \
                 {limit:e} for this size; rescale the costs"
            ),
        ));
    }
    Ok(())
}

/// [`Error::Infeasible`]: `k` pairs asked for, at most `maximum` disjoint ones in the support.
pub(super) fn infeasible_k(k: usize, maximum: usize) -> Error {
    Error::Infeasible {
        message: format!(
            "the support admits at most {maximum} disjoint pairs, {k} were asked for (`k`)"
        ),
        maximum,
    }
}

/// [`Error::Infeasible`]: every one of `n_rows` rows asked for, at most `maximum` matched at
/// once, `row` left over.
pub(super) fn rows_infeasible(maximum: usize, n_rows: usize, row: usize) -> Error {
    Error::Infeasible {
        message: format!(
            "the support cannot match every row: at most {maximum} of the {n_rows} rows can \
             be matched at once (row {row} is left over)"
        ),
        maximum,
    }
}
