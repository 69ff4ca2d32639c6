//! The one error type of the core crate.
//!
//! Every variant carries a message written for the end user: it names the argument (as the
//! Python API calls it) and says what was expected and what came. The glue crate maps
//! [`Error::InvalidInput`] to `ValueError` and [`Error::Infeasible`] to
//! `globalmatch.InfeasibleError`.

/// Errors returned by the core solvers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// Malformed input: a shape, index, value or option that does not fit.
    #[error("`{arg}` {message}")]
    InvalidInput {
        /// The argument at fault, as the public API names it (`cost`, `support`, `k`, ...).
        arg: &'static str,
        /// What was expected and what came.
        message: String,
    },
    /// The support admits fewer disjoint pairs than the constraint asks for.
    #[error("{message}")]
    Infeasible {
        /// Explanation, stating the maximum the support admits.
        message: String,
        /// Size of a maximum matching of the support.
        maximum: usize,
    },
}

impl Error {
    pub(crate) fn invalid(arg: &'static str, message: impl Into<String>) -> Self {
        Error::InvalidInput {
            arg,
            message: message.into(),
        }
    }
}

/// Result alias of the core crate.
pub type Result<T> = std::result::Result<T, Error>;
