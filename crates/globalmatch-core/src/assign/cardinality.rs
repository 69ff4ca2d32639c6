//! Maximum-cardinality matching of the support (Hopcroft & Karp 1973), costs ignored:
//! `O(m sqrt(n))` time, `O(m)` memory. It tells before any weighted work how many disjoint
//! pairs the support admits (`k_max`), so that infeasible requests fail at once and the
//! maximum-cardinality problem can take the row-complete path when `k_max` fills a side.

use crate::graph::CostGraph;

const NONE: u32 = u32::MAX;

/// The support as compact adjacency lists (columns of each row).
struct Adjacency {
    ptr: Vec<usize>,
    cols: Vec<u32>,
}

impl Adjacency {
    fn new<G: CostGraph>(g: &G) -> Self {
        let mut ptr = Vec::with_capacity(g.n_rows() + 1);
        let mut cols = Vec::with_capacity(g.nnz());
        ptr.push(0);
        for i in 0..g.n_rows() {
            g.for_each_in_row(i, |j, _| cols.push(j as u32));
            ptr.push(cols.len());
        }
        Adjacency { ptr, cols }
    }

    fn row(&self, i: usize) -> &[u32] {
        &self.cols[self.ptr[i]..self.ptr[i + 1]]
    }
}

/// Size of a maximum matching of the support.
pub(crate) fn maximum_matching_size<G: CostGraph>(g: &G) -> usize {
    maximum_matching(g).0
}

/// Size of a maximum matching of the support and the first row it leaves unmatched.
pub(crate) fn maximum_matching<G: CostGraph>(g: &G) -> (usize, Option<usize>) {
    let adj = Adjacency::new(g);
    let (size, row_match, _) = hopcroft_karp(&adj, g.n_rows(), g.n_cols());
    (size, row_match.iter().position(|&j| j == NONE))
}

/// A maximum matching: its size and the partner of every row and column (`NONE` if none).
fn hopcroft_karp(adj: &Adjacency, n1: usize, n2: usize) -> (usize, Vec<u32>, Vec<u32>) {
    let mut row_match = vec![NONE; n1];
    let mut col_match = vec![NONE; n2];
    // Greedy start: each row takes its first free column.
    let mut size = 0;
    for (i, slot) in row_match.iter_mut().enumerate() {
        if let Some(&j) = adj.row(i).iter().find(|&&j| col_match[j as usize] == NONE) {
            *slot = j;
            col_match[j as usize] = i as u32;
            size += 1;
        }
    }
    let mut dist = vec![u32::MAX; n1];
    let mut queue = Vec::with_capacity(n1);
    // Per-row resume position in its adjacency list, and the DFS stack.
    let mut next = vec![0usize; n1];
    let mut stack: Vec<u32> = Vec::new();
    loop {
        // BFS layers from the free rows over alternating paths.
        queue.clear();
        for i in 0..n1 {
            if row_match[i] == NONE {
                dist[i] = 0;
                queue.push(i as u32);
            } else {
                dist[i] = u32::MAX;
            }
        }
        // The layer of the shortest augmenting paths: rows beyond it are not expanded (the
        // search below may still end a path one layer later through a row labelled before
        // the layer was known; any augmenting path is valid).
        let mut last = u32::MAX;
        let mut head = 0;
        while head < queue.len() {
            let i = queue[head] as usize;
            head += 1;
            if dist[i] > last {
                break;
            }
            for &j in adj.row(i) {
                let r = col_match[j as usize];
                if r == NONE {
                    last = last.min(dist[i]);
                } else if dist[r as usize] == u32::MAX && dist[i] < last {
                    dist[r as usize] = dist[i] + 1;
                    queue.push(r);
                }
            }
        }
        if last == u32::MAX {
            return (size, row_match, col_match);
        }
        // Vertex-disjoint shortest augmenting paths along the layers (iterative DFS).
        next.copy_from_slice(&adj.ptr[..n1]);
        for root in 0..n1 {
            if row_match[root] != NONE {
                continue;
            }
            stack.clear();
            stack.push(root as u32);
            while let Some(&top) = stack.last() {
                let i = top as usize;
                if next[i] == adj.ptr[i + 1] {
                    dist[i] = u32::MAX; // dead end: never visit again this phase
                    stack.pop();
                    continue;
                }
                let j = adj.cols[next[i]];
                next[i] += 1;
                let r = col_match[j as usize];
                if r == NONE {
                    // Augment along the stack: each row takes the column it was trying.
                    for &row in stack.iter().rev() {
                        let row = row as usize;
                        let col = adj.cols[next[row] - 1];
                        row_match[row] = col;
                        col_match[col as usize] = row as u32;
                    }
                    size += 1;
                    for &row in &stack {
                        dist[row as usize] = u32::MAX;
                    }
                    break;
                }
                if dist[r as usize] == dist[i].wrapping_add(1) {
                    stack.push(r);
                }
            }
        }
    }
}

/// The Dulmage-Mendelsohn split of a support whose maximum matching leaves rows and
/// columns over. `Z` is the set of nodes reachable from the unmatched rows of a maximum
/// matching by alternating paths. Every maximum matching then
///
/// * matches every row outside `Z` to a column outside `Z` (part `B`, row-complete), and
/// * matches every column in `Z` to a row in `Z` (part `A`, column-complete);
///
/// no pair runs from a row in `Z` to a column outside it, and the pairs from rows outside
/// `Z` to columns in `Z` are in no maximum matching (both ends are in the König cover).
/// So the least-cost maximum matching is a row-complete problem on `B` plus a
/// column-complete one on `A`.
pub(crate) struct Split {
    /// Size of a maximum matching.
    pub size: usize,
    /// `row_in_z[i]`: row `i` is in `Z` (part `A`).
    pub row_in_z: Vec<bool>,
    /// `col_in_z[j]`: column `j` is in `Z` (part `A`).
    pub col_in_z: Vec<bool>,
}

/// The split of [`Split`], from one maximum matching.
pub(crate) fn deficiency_split<G: CostGraph>(g: &G) -> Split {
    let (n1, n2) = (g.n_rows(), g.n_cols());
    let adj = Adjacency::new(g);
    let (size, row_match, col_match) = hopcroft_karp(&adj, n1, n2);
    let mut row_in_z = vec![false; n1];
    let mut col_in_z = vec![false; n2];
    let mut queue: Vec<u32> = (0..n1 as u32)
        .filter(|&i| row_match[i as usize] == NONE)
        .collect();
    for &i in &queue {
        row_in_z[i as usize] = true;
    }
    let mut head = 0;
    while head < queue.len() {
        let i = queue[head] as usize;
        head += 1;
        for &j in adj.row(i) {
            let ju = j as usize;
            if col_in_z[ju] || row_match[i] == j {
                continue;
            }
            col_in_z[ju] = true;
            let r = col_match[ju];
            if r != NONE && !row_in_z[r as usize] {
                row_in_z[r as usize] = true;
                queue.push(r);
            }
        }
    }
    Split {
        size,
        row_in_z,
        col_in_z,
    }
}
