//! Conflict-free feature tracks over many views.
//!
//! The pairwise matches of a collection link keypoints of different images; the connected
//! components of that graph are the tracks a structure-from-motion mapper triangulates. A
//! track that holds two keypoints of one image is inconsistent: at least one of its links is
//! wrong (a match along the epipolar line to the wrong one of two similar points, which no
//! two-view test can reject). [`conflict_free_tracks`] keeps a maximal set of links whose
//! tracks are all consistent, taking the links in a given order of confidence (Kruskal's
//! greedy rule on a union-find: a link is kept when it joins two tracks that share no
//! image, or lies inside one track already).

use crate::{Error, Result};

/// Which links to keep so that no track holds two keypoints of one image.
///
/// `image[v]` is the image of keypoint `v`; link `e` joins keypoints `u[e]` and `v[e]`.
/// Links are taken in the order `order` (a permutation of `0..u.len()`, most trusted first);
/// link `e` is kept when its two keypoints are in one track already, or their tracks have no
/// image in common. Returns one flag per link. A graph whose tracks are already consistent
/// keeps every link, so the result is idempotent; the same input gives the same output.
///
/// Cost: `O(m α(n) + n log n)` with small-to-large merging of the tracks' image lists.
///
/// # Errors
/// [`Error::InvalidInput`] when `u`, `v` and `order` differ in length, a keypoint index is
/// out of range, `order` is not a permutation, or a link joins a keypoint to its own image.
pub fn conflict_free_tracks(
    image: &[u32],
    u: &[u32],
    v: &[u32],
    order: &[u32],
) -> Result<Vec<bool>> {
    let m = u.len();
    if v.len() != m || order.len() != m {
        return Err(Error::invalid(
            "links",
            format!(
                "needs as many second ends and order entries as first ends ({m}), got {} and {}",
                v.len(),
                order.len()
            ),
        ));
    }
    let n = image.len();
    for (e, (&a, &b)) in u.iter().zip(v).enumerate() {
        let (a, b) = (a as usize, b as usize);
        if a >= n || b >= n {
            return Err(Error::invalid(
                "links",
                format!("link {e} names keypoint {} but there are {n}", a.max(b)),
            ));
        }
        if image[a] == image[b] {
            return Err(Error::invalid(
                "links",
                format!(
                    "link {e} joins keypoints {a} and {b} of the same image {}",
                    image[a]
                ),
            ));
        }
    }
    let mut seen = vec![false; m];
    for &e in order {
        let e = e as usize;
        if e >= m || std::mem::replace(&mut seen[e], true) {
            return Err(Error::invalid(
                "order",
                format!("must be a permutation of 0..{m}, got a repeated or out-of-range {e}"),
            ));
        }
    }

    // Union-find over keypoints; a root holds its track's images, sorted.
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let mut images: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut keep = vec![false; m];
    let mut merged = Vec::new();
    for &e in order {
        let e = e as usize;
        let a = find(&mut parent, u[e]);
        let b = find(&mut parent, v[e]);
        if a == b {
            keep[e] = true;
            continue;
        }
        let (ia, ib) = (track(&images, image, a), track(&images, image, b));
        if share(ia, ib) {
            continue;
        }
        merged.clear();
        merge_sorted(ia, ib, &mut merged);
        let (big, small) = if ia.len() >= ib.len() { (a, b) } else { (b, a) };
        parent[small as usize] = big;
        images[small as usize] = Vec::new();
        std::mem::swap(&mut images[big as usize], &mut merged);
        keep[e] = true;
    }
    Ok(keep)
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let p = parent[x as usize];
        parent[x as usize] = parent[p as usize];
        x = p;
    }
    x
}

/// A root's images: its list, or its own keypoint's image while it is alone.
fn track<'a>(images: &'a [Vec<u32>], image: &'a [u32], root: u32) -> &'a [u32] {
    let list = &images[root as usize];
    if list.is_empty() {
        std::slice::from_ref(&image[root as usize])
    } else {
        list
    }
}

fn share(a: &[u32], b: &[u32]) -> bool {
    let (small, big) = if a.len() <= b.len() { (a, b) } else { (b, a) };
    if small.len() * 8 < big.len() {
        return small.iter().any(|x| big.binary_search(x).is_ok());
    }
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => return true,
        }
    }
    false
}

fn merge_sorted(a: &[u32], b: &[u32], out: &mut Vec<u32>) {
    out.reserve(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i] < b[j] {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Tracks of the kept links: does any hold two keypoints of one image?
    fn consistent(image: &[u32], u: &[u32], v: &[u32], keep: &[bool]) -> bool {
        let mut parent: Vec<u32> = (0..image.len() as u32).collect();
        for e in 0..u.len() {
            if keep[e] {
                let (a, b) = (find(&mut parent, u[e]), find(&mut parent, v[e]));
                parent[a as usize] = b;
            }
        }
        let mut seen = std::collections::HashSet::new();
        (0..image.len() as u32).all(|x| seen.insert((find(&mut parent, x), image[x as usize])))
    }

    #[test]
    fn a_wrong_link_between_two_tracks_is_dropped() {
        // Images 0, 1, 2 with keypoints 0-1, 2-3, 4-5: two true tracks 0-2-4 and 1-3-5, and
        // a wrong link 0-3 taken last.
        let image = [0, 0, 1, 1, 2, 2];
        let (u, v) = ([0, 2, 1, 3, 0], [2, 4, 3, 5, 3]);
        let keep = conflict_free_tracks(&image, &u, &v, &[0, 1, 2, 3, 4]).unwrap();
        assert_eq!(keep, [true, true, true, true, false]);
        // Taken first, the wrong link wins and two true ones go instead.
        let keep = conflict_free_tracks(&image, &u, &v, &[4, 0, 1, 2, 3]).unwrap();
        assert!(keep[4] && consistent(&image, &u, &v, &keep));
        assert_eq!(keep, [false, true, false, true, true]);
    }

    #[test]
    fn bad_input_names_the_argument() {
        let image = [0, 1];
        let e = conflict_free_tracks(&image, &[0], &[2], &[0]).unwrap_err();
        assert!(e.to_string().contains("keypoint 2"), "{e}");
        let e = conflict_free_tracks(&[0, 0], &[0], &[1], &[0]).unwrap_err();
        assert!(e.to_string().contains("same image"), "{e}");
        let e = conflict_free_tracks(&image, &[0, 0], &[1, 1], &[0, 0]).unwrap_err();
        assert!(e.to_string().contains("`order`"), "{e}");
        let e = conflict_free_tracks(&image, &[0], &[1, 1], &[0]).unwrap_err();
        assert!(e.to_string().contains("`links`"), "{e}");
    }

    proptest! {
        /// Against brute force: the kept tracks are consistent, every dropped link would
        /// make its tracks inconsistent when it is reached, and a second pass keeps all.
        #[test]
        fn greedy_keeps_a_maximal_consistent_set(
            n_img in 2u32..5,
            per in 1usize..4,
            raw in proptest::collection::vec((0usize..16, 0usize..16), 0..40),
            seed in 0u64..1000,
        ) {
            let image: Vec<u32> = (0..n_img).flat_map(|i| std::iter::repeat_n(i, per)).collect();
            let n = image.len();
            let (mut u, mut v) = (Vec::new(), Vec::new());
            for (a, b) in raw {
                let (a, b) = (a % n, b % n);
                if image[a] != image[b] {
                    u.push(a as u32);
                    v.push(b as u32);
                }
            }
            let m = u.len();
            let mut order: Vec<u32> = (0..m as u32).collect();
            let mut rng = crate::status::Rng::new(seed);
            for i in (1..m).rev() {
                order.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
            }
            let keep = conflict_free_tracks(&image, &u, &v, &order).unwrap();
            prop_assert!(consistent(&image, &u, &v, &keep));
            // Maximal in the greedy sense: adding a dropped link to the links kept before
            // it breaks consistency.
            for (pos, &e) in order.iter().enumerate() {
                let e = e as usize;
                if !keep[e] {
                    let mut trial = vec![false; m];
                    for &f in &order[..pos] {
                        trial[f as usize] = keep[f as usize];
                    }
                    trial[e] = true;
                    prop_assert!(!consistent(&image, &u, &v, &trial));
                }
            }
            let kept: Vec<usize> = (0..m).filter(|&e| keep[e]).collect();
            let (u2, v2): (Vec<u32>, Vec<u32>) = kept.iter().map(|&e| (u[e], v[e])).unzip();
            let order2: Vec<u32> = (0..kept.len() as u32).collect();
            let again = conflict_free_tracks(&image, &u2, &v2, &order2).unwrap();
            prop_assert!(again.iter().all(|&k| k));
        }
    }
}
