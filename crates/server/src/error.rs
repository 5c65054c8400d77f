//! The one error type of the server crate.

use std::net::SocketAddr;

use swarmsteer_core::CoreError;
use swarmsteer_io::IoError;

/// What went wrong: starting the server, or a request that cannot be carried out.
/// Every request error becomes an HTTP status ([`ServerError::status`]) and a JSON
/// body `{"error": "<message>"}`; the server keeps serving.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ServerError {
    /// The address could not be bound (in use, not an address of this machine, no
    /// permission).
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// The server's runtime or one of its threads could not be started.
    #[error("cannot start the server: {0}")]
    Start(std::io::Error),
    /// A scenario or map could not be read or prepared.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A computation refused its input or failed (`context` says which).
    #[error("{context}: {source}")]
    Core {
        /// What was being done.
        context: String,
        /// The core's error.
        source: CoreError,
    },
    /// A request that cannot be carried out as asked: malformed JSON, a value out of
    /// range, an unknown action or policy.
    #[error("{0}")]
    BadRequest(String),
    /// A request body larger than the server accepts.
    #[error("the request body is larger than the limit of {limit} bytes")]
    TooLarge {
        /// The limit, bytes.
        limit: usize,
    },
    /// A change asked of a read-only viewer (`swarmsteer control --viewer`).
    #[error("this viewer is read-only: it shows what a closed-loop controller sees")]
    ReadOnly,
    /// No such page or endpoint.
    #[error("no such endpoint: {0}")]
    NotFound(String),
    /// A failure inside the server (a request's work ended unexpectedly).
    #[error("internal error: {0}")]
    Internal(String),
    /// The endpoint exists but not with this method.
    #[error("method {method} is not allowed on {path}")]
    MethodNotAllowed {
        /// The request's method.
        method: String,
        /// The request's path.
        path: String,
    },
}

impl ServerError {
    /// The HTTP status of the error: 400 for bad requests and refused input, 403
    /// read-only, 404, 405, 413 too large, 500 for failures of the server itself or
    /// of a solve.
    pub fn status(&self) -> u16 {
        match self {
            Self::BadRequest(_) | Self::Io(_) => 400,
            Self::Core { source, .. } => match source {
                CoreError::SolverFailed { .. } => 500,
                _ => 400,
            },
            Self::ReadOnly => 403,
            Self::NotFound(_) => 404,
            Self::MethodNotAllowed { .. } => 405,
            Self::TooLarge { .. } => 413,
            Self::Bind { .. } | Self::Start(_) | Self::Internal(_) => 500,
        }
    }

    /// A core error, with what was being done.
    pub fn core(context: impl Into<String>, source: CoreError) -> Self {
        Self::Core {
            context: context.into(),
            source,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses() {
        assert_eq!(ServerError::BadRequest("x".into()).status(), 400);
        assert_eq!(ServerError::ReadOnly.status(), 403);
        assert_eq!(ServerError::TooLarge { limit: 1 }.status(), 413);
        let outside = CoreError::NoRobots;
        assert_eq!(ServerError::core("target", outside).status(), 400);
        let failed = CoreError::SolverFailed {
            solver: "multigrid",
            reason: "no convergence".into(),
        };
        let e = ServerError::core("solving", failed);
        assert_eq!(e.status(), 500);
        assert!(e.to_string().starts_with("solving: "), "{e}");
    }
}
