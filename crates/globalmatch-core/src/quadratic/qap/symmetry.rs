//! Symmetries of the location matrix `B`: the orbits of the locations under the
//! automorphisms of `B` (permutations of the locations keeping `B`), found by a bounded
//! backtracking. Locations in one orbit root subtrees of equal optimum, so a search places a
//! facility on one location per orbit.

use super::branching::NONE;

/// Orbits of the locations under automorphisms of `b` (permutations `s` with
/// `b[s(u)][s(v)] = b[u][v]` for all `u, v`), as found by a bounded backtracking search: two
/// locations share an orbit only when an automorphism mapping one to the other was found.
/// Per location the least member of its orbit; `None` when every orbit is a single location.
pub(super) fn location_orbits(n: usize, b: &[f64], fixed: &[usize]) -> Option<Vec<usize>> {
    if n < 2 {
        return None;
    }
    // Row signatures: the diagonal entry and the sorted off-diagonal rows and columns.
    let sig = |u: usize| {
        let mut r: Vec<f64> = (0..n).filter(|&v| v != u).map(|v| b[u * n + v]).collect();
        let mut c: Vec<f64> = (0..n).filter(|&v| v != u).map(|v| b[v * n + u]).collect();
        r.sort_by(f64::total_cmp);
        c.sort_by(f64::total_cmp);
        (b[u * n + u], r, c)
    };
    let sigs: Vec<_> = (0..n).map(sig).collect();
    let mut orbit: Vec<usize> = (0..n).collect();
    let find = |o: &[usize], mut u: usize| {
        while o[u] != u {
            u = o[u];
        }
        u
    };
    let mut budget = 200_000usize;
    for t in (1..n).filter(|t| !fixed.contains(t)) {
        if find(&orbit, t) != t {
            continue;
        }
        for r in (0..t).filter(|r| !fixed.contains(r)) {
            if find(&orbit, r) != r || sigs[r] != sigs[t] {
                continue;
            }
            // Search an automorphism with s(r) = t.
            let mut img = vec![NONE; n];
            let mut used = vec![false; n];
            for &f in fixed {
                img[f] = f;
                used[f] = true;
            }
            img[r] = t;
            used[t] = true;
            let order: Vec<usize> = fixed
                .iter()
                .copied()
                .chain(std::iter::once(r))
                .chain((0..n).filter(|&u| u != r && !fixed.contains(&u)))
                .collect();
            let start = fixed.len() + 1;
            // The fixed points and r -> t must agree with each other first.
            let ok = order[..start].iter().all(|&u| {
                order[..start]
                    .iter()
                    .all(|&v| b[u * n + v] == b[img[u] * n + img[v]])
            });
            if ok && extend(n, b, &sigs, &order, start, &mut img, &mut used, &mut budget) {
                let (a, c) = (find(&orbit, r), find(&orbit, t));
                let (lo, hi) = (a.min(c), a.max(c));
                orbit[hi] = lo;
                break;
            }
        }
    }
    let out: Vec<usize> = (0..n).map(|u| find(&orbit, u)).collect();
    (out.iter().enumerate().any(|(u, &o)| o != u)).then_some(out)
}

/// Extends the partial automorphism `img` along `order` from position `k`.
#[allow(clippy::too_many_arguments)]
fn extend<S: PartialEq>(
    n: usize,
    b: &[f64],
    sigs: &[S],
    order: &[usize],
    k: usize,
    img: &mut [usize],
    used: &mut [bool],
    budget: &mut usize,
) -> bool {
    if k == n {
        return true;
    }
    let u = order[k];
    for w in 0..n {
        if used[w] || sigs[u] != sigs[w] {
            continue;
        }
        if *budget == 0 {
            return false;
        }
        *budget -= 1;
        let fits = order[..k]
            .iter()
            .all(|&v| b[u * n + v] == b[w * n + img[v]] && b[v * n + u] == b[img[v] * n + w]);
        if fits {
            img[u] = w;
            used[w] = true;
            if extend(n, b, sigs, order, k + 1, img, used, budget) {
                return true;
            }
            img[u] = NONE;
            used[w] = false;
        }
    }
    false
}
