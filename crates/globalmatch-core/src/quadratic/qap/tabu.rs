//! Robust tabu search for the Koopmans-Beckmann QAP (Taillard 1991): swaps of two
//! facilities' locations, with the `O(1)` update of the swap gains, aspiration and random
//! tabu tenures. It gives the exact search its first incumbent.

use super::qap_cost;
use crate::status::{Rng, Stopper};

/// The change of the cost when facilities `r` and `s` swap locations (`O(n)`).
pub(super) fn swap_delta(n: usize, a: &[f64], b: &[f64], p: &[usize], r: usize, s: usize) -> f64 {
    let (pr, ps) = (p[r], p[s]);
    let aa = |i: usize, k: usize| a[i * n + k];
    let bb = |i: usize, k: usize| b[i * n + k];
    let mut d = (aa(r, r) - aa(s, s)) * (bb(ps, ps) - bb(pr, pr))
        + (aa(r, s) - aa(s, r)) * (bb(ps, pr) - bb(pr, ps));
    for (k, &pk) in p.iter().enumerate() {
        if k != r && k != s {
            d += (aa(k, r) - aa(k, s)) * (bb(pk, ps) - bb(pk, pr))
                + (aa(r, k) - aa(s, k)) * (bb(ps, pk) - bb(pr, pk));
        }
    }
    d
}

/// Robust tabu search from `p` (improved in place); returns the best cost, left in `p`.
pub(super) fn robust_tabu(
    n: usize,
    a: &[f64],
    b: &[f64],
    p: &mut [usize],
    iters: usize,
    rng: &mut Rng,
    stop: &Stopper<'_>,
) -> f64 {
    let mut cur = qap_cost(n, a, b, p);
    let mut best = cur;
    let mut best_p = p.to_vec();
    if n < 2 {
        return best;
    }
    let mut delta = vec![0.0; n * n];
    for r in 0..n {
        for s in r + 1..n {
            delta[r * n + s] = swap_delta(n, a, b, p, r, s);
        }
    }
    // last[i * n + loc]: the iteration when facility i last left location loc.
    let mut last = vec![-(n as i64) * (n as i64) * 10; n * n];
    let aspiration = (n * n * 5) as i64;
    let mut tenure = n as i64;
    let (aa, bb) = (
        |i: usize, k: usize| a[i * n + k],
        |i: usize, k: usize| b[i * n + k],
    );
    for it in 0..iters as i64 {
        if it % (2 * n as i64) == 0 {
            tenure = ((0.9 + 0.2 * rng.uniform()) * n as f64) as i64 + 1;
            if stop.should_stop() {
                break;
            }
        }
        let mut pick: Option<(usize, usize)> = None;
        let mut pick_d = f64::INFINITY;
        let mut already_aspired = false;
        for r in 0..n {
            for s in r + 1..n {
                let d = delta[r * n + s];
                let old_r = last[r * n + p[s]];
                let old_s = last[s * n + p[r]];
                let autorized = (old_r < it - tenure || old_s < it - tenure)
                    || cur + d < best - 1e-9 * best.abs().max(1.0);
                let aspired = old_r < it - aspiration && old_s < it - aspiration;
                let take = if aspired {
                    !already_aspired || d < pick_d
                } else {
                    !already_aspired && autorized && d < pick_d
                };
                if take {
                    pick = Some((r, s));
                    pick_d = d;
                    if aspired {
                        already_aspired = true;
                    }
                }
            }
        }
        let Some((u, v)) = pick else { continue };
        p.swap(u, v);
        cur += pick_d;
        last[u * n + p[v]] = it;
        last[v * n + p[u]] = it;
        if cur < best - 1e-9 * best.abs().max(1.0) {
            best = cur;
            best_p.copy_from_slice(p);
        }
        // Update the gains (Taillard's O(1) rule for pairs disjoint from {u, v}).
        for r in 0..n {
            for s in r + 1..n {
                if r != u && r != v && s != u && s != v {
                    let (pr, ps, pu, pv) = (p[r], p[s], p[u], p[v]);
                    delta[r * n + s] += (aa(u, r) - aa(u, s) + aa(v, s) - aa(v, r))
                        * (bb(pv, pr) - bb(pv, ps) + bb(pu, ps) - bb(pu, pr))
                        + (aa(r, u) - aa(s, u) + aa(s, v) - aa(r, v))
                            * (bb(pr, pv) - bb(ps, pv) + bb(ps, pu) - bb(pr, pu));
                } else {
                    delta[r * n + s] = swap_delta(n, a, b, p, r, s);
                }
            }
        }
    }
    p.copy_from_slice(&best_p);
    best
}
