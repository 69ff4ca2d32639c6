//! The one error type of the core crate.
//!
//! Every variant carries a message written for the end user: it names the argument (as the
//! Python API calls it) and says what was expected and what came. The glue crate maps
//! [`Error::InvalidInput`] to `ValueError`, [`Error::Infeasible`] to
//! `globalmatch.InfeasibleError` and [`Error::Internal`] (a broken invariant of the solver,
//! never the caller's fault) to `RuntimeError`.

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
    /// A broken invariant of a solver: a bug, not bad input.
    #[error("internal error ({context}): {message}; please report it")]
    Internal {
        /// The solver or step where it happened.
        context: &'static str,
        /// What went wrong.
        message: String,
    },
}

impl Error {
    pub(crate) fn invalid(arg: &'static str, message: impl Into<String>) -> Self {
        Error::InvalidInput {
            arg,
            message: message.into(),
        }
    }

    pub(crate) fn internal(context: &'static str, message: impl Into<String>) -> Self {
        Error::Internal {
            context,
            message: message.into(),
        }
    }

    /// An error of a linear solve on data the caller has already validated: any input error
    /// there is a broken invariant of the calling solver, so it becomes [`Error::Internal`].
    pub(crate) fn from_validated(context: &'static str, err: Error) -> Self {
        match err {
            Error::InvalidInput { arg, message } => {
                Error::internal(context, format!("`{arg}` {message}"))
            }
            other => other,
        }
    }
}

/// Result alias of the core crate.
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::Error;

    #[test]
    fn an_input_error_of_validated_data_is_internal() {
        let err = Error::from_validated("branch_and_bound", Error::invalid("k", "must be <= 3"));
        assert_eq!(
            err,
            Error::Internal {
                context: "branch_and_bound",
                message: "`k` must be <= 3".into()
            }
        );
        assert!(err
            .to_string()
            .starts_with("internal error (branch_and_bound): `k`"));
        let infeasible = Error::Infeasible {
            message: "at most 1 pair".into(),
            maximum: 1,
        };
        assert_eq!(Error::from_validated("x", infeasible.clone()), infeasible);
    }
}
