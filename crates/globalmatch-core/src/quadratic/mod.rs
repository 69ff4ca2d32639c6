//! Quadratic (and, through concavification, other C^2) criteria over partial permutations.
//!
//! Paper Secs. 2.7, 2.10 and 3: the variables are the support pairs of one or more blocks
//! ([`Block`]), the feasible set is the block-diagonal polytope of partial permutations, and
//! the objective is `J(q) = q^T Q q + c^T q` ([`QuadraticProblem`]).
//!
//! * [`concave`]: `J_eps`, equal to `J` at every vertex and concave on the polytope.
//! * [`frank_wolfe`](frank_wolfe::frank_wolfe): multi-start vertex descent on `J_eps` with an
//!   exchange local search (fast, no certificate).
//! * [`branch_and_bound`](bnb::branch_and_bound): exact best-first search with
//!   Gilmore-Lawler bounds; every result carries a lower bound.
//! * [`frank_wolfe_general`](general::frank_wolfe_general): any C^2 criterion given by its
//!   value and gradient, with a bound on its Hessian (no certificate).
//! * [`ranking`](ranking::ranking): the paper's extreme-point ranking (Cabot & Francis) on
//!   the Gilmore-Lawler underestimator, by Murty's k-best matchings.
//! * [`solve_trinocular`](trinocular::solve_trinocular): three views in a chain (`P12`, `P23`
//!   and the compound `P13 = P12 P23`, paper Sec. 4.2), exact by a Lagrangian bound (the
//!   three-index assignment LP) and branch-and-bound.
//! * [`solve_qap`](qap::solve_qap): the dense Koopmans-Beckmann QAP (`from_qap` problems),
//!   exact by depth-first branch-and-bound with Gilmore-Lawler bounds in the
//!   Koopmans-Beckmann form and a robust tabu search incumbent.

pub mod bnb;
mod child_bounds;
pub mod concave;
pub mod frank_wolfe;
pub mod general;
mod gilmore_lawler;
pub mod graph_match;
mod lap;
mod problem;
pub mod qap;
pub mod ranking;
mod reform;
pub mod trinocular;

pub use bnb::{branch_and_bound, BnbOptions, Limits, QuadraticSolution, Status};
pub use frank_wolfe::{frank_wolfe, FwOptions, FwResult, Rng, Stopper};
pub use general::{frank_wolfe_general, GeneralOptions, GeneralResult};
pub use graph_match::{solve_graph_matching, GmOptions, GmSolution, GraphMatchProblem};
pub use problem::{Block, QuadraticProblem};
pub use qap::{qap_cost, solve_qap, QapBound, QapOptions};
pub use ranking::{heuristic, ranking};
pub use trinocular::{solve_trinocular, TrinocularOptions, TrinocularProblem, TrinocularSolution};
