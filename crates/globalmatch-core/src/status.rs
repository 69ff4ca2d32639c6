//! How a solve ends and what stops it, shared by every solver of the crate.
//!
//! * [`Status`]: the outcome, with the lowercase names of the Python API (`optimal`,
//!   `time_limit`, `node_limit`, `iteration_limit`, `interrupted`, `heuristic`). Limits are
//!   outcomes, never errors.
//! * [`Limits`]: the time and node limits and the optimality tolerance of an exact search.
//! * [`Stopper`]: a time limit and the caller's interrupt check (Ctrl-C in Python), polled at
//!   most every 20 ms.
//! * [`Rng`]: the small deterministic generator behind every random start (seeded by the
//!   caller, so the same input gives the same output).

use std::time::Instant;

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The gap is closed: the objective is the global minimum (within the tolerance).
    Optimal,
    /// The time limit was reached first.
    TimeLimit,
    /// The node limit was reached first.
    NodeLimit,
    /// The caller's interrupt check asked to stop.
    Interrupted,
    /// A heuristic finished without a certificate (Frank-Wolfe).
    Heuristic,
    /// An iteration limit was reached first.
    IterationLimit,
}

impl Status {
    /// The lowercase name used by the Python API.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Optimal => "optimal",
            Status::TimeLimit => "time_limit",
            Status::NodeLimit => "node_limit",
            Status::Interrupted => "interrupted",
            Status::Heuristic => "heuristic",
            Status::IterationLimit => "iteration_limit",
        }
    }
}

/// The limits of an exact search. Reaching one is an outcome (a [`Status`]), never an error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Seconds; `None` for no limit.
    pub time_limit: Option<f64>,
    /// Largest number of nodes bounded (vertices ranked); `None` for no limit.
    pub node_limit: Option<usize>,
    /// Relative optimality tolerance: stop when `incumbent - bound <= tol * max(1, |incumbent|)`.
    pub tol: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            time_limit: None,
            node_limit: None,
            tol: 1e-9,
        }
    }
}

impl Limits {
    /// `tol * max(1, |incumbent|)`: the absolute gap at which the search is optimal.
    pub fn gap(&self, incumbent: f64) -> f64 {
        self.tol * incumbent.abs().max(1.0)
    }

    /// Whether `nodes` nodes reach the node limit.
    pub fn nodes_reached(&self, nodes: usize) -> bool {
        self.node_limit.is_some_and(|m| nodes >= m)
    }
}

/// A small deterministic generator (xorshift64*), seeded by the caller.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed (any value; 0 is remapped).
    pub fn new(seed: u64) -> Self {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15 | 1)
    }
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Stops long runs: a time limit and a caller's interrupt check, polled at most every 20 ms.
pub struct Stopper<'a> {
    start: Instant,
    time_limit: Option<f64>,
    interrupt: &'a (dyn Fn() -> bool + Sync),
    last_poll: std::cell::Cell<f64>,
    /// Set once the interrupt check returned true.
    pub interrupted: std::cell::Cell<bool>,
}

impl<'a> Stopper<'a> {
    /// A stopper started now.
    pub fn new(time_limit: Option<f64>, interrupt: &'a (dyn Fn() -> bool + Sync)) -> Self {
        Stopper {
            start: Instant::now(),
            time_limit,
            interrupt,
            last_poll: std::cell::Cell::new(0.0),
            interrupted: std::cell::Cell::new(false),
        }
    }
    /// Seconds since the start.
    pub fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }
    /// Whether the time limit has passed.
    pub fn timed_out(&self) -> bool {
        self.time_limit.is_some_and(|t| self.elapsed() >= t)
    }
    /// Whether to stop now (time limit or interrupt).
    pub fn should_stop(&self) -> bool {
        if self.interrupted.get() {
            return true;
        }
        let now = self.elapsed();
        if now - self.last_poll.get() >= 0.02 {
            self.last_poll.set(now);
            if (self.interrupt)() {
                self.interrupted.set(true);
                return true;
            }
        }
        self.timed_out()
    }
    /// The status a search ends with if it must stop now ([`Status::Interrupted`] or
    /// [`Status::TimeLimit`]), or `None` to go on.
    pub fn stop_status(&self) -> Option<Status> {
        if !self.should_stop() {
            return None;
        }
        Some(if self.interrupted.get() {
            Status::Interrupted
        } else {
            Status::TimeLimit
        })
    }
}
