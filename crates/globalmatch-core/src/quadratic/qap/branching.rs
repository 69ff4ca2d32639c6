//! What both QAP searches share at a node: the pruning test, the line (facility or location)
//! to branch on, and the children it yields.

pub(super) const NONE: usize = usize::MAX;

/// A child: facility, location, estimate.
pub(super) type Child = (usize, usize, f64);

/// Whether a subtree whose bound is `bound` cannot hold anything better than `incumbent`
/// (within the `slack` the gap limit allows). With integer data every objective is an
/// integer, so a bound above `incumbent - 1` (up to rounding) prunes too.
pub(super) fn prunes(bound: f64, incumbent: f64, slack: f64, integral: bool) -> bool {
    (integral && bound > incumbent - 1.0 + 1e-9 * incumbent.abs().max(1.0))
        || bound >= incumbent - slack
}

/// The line to branch on: the facility (`by_row`) or location `x` of the `m x m` reduced
/// costs `red` whose placements leave the fewest children that `pruned` keeps (ties: the
/// largest sum of reduced costs), with that count; `None` when `m == 0`.
pub(super) fn branching_line(
    m: usize,
    red: impl Fn(usize, usize) -> f64,
    pruned: impl Fn(f64) -> bool,
) -> Option<(bool, usize, usize)> {
    let mut best: Option<(bool, usize, usize, f64)> = None;
    for by_row in [true, false] {
        for x in 0..m {
            let (mut count, mut sum) = (0usize, 0.0);
            for y in 0..m {
                let r = if by_row { red(x, y) } else { red(y, x) };
                sum += r;
                if !pruned(r) {
                    count += 1;
                }
            }
            if best.is_none_or(|(_, _, c, su)| count < c || (count == c && sum > su)) {
                best = Some((by_row, x, count, sum));
            }
        }
    }
    best.map(|(by_row, x, count, _)| (by_row, x, count))
}
