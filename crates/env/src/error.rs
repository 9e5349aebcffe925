//! Typed errors of the environment crate.

use std::path::Path;

/// A scenario that cannot be read or is invalid. The message names the offending field.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Neither a built-in scenario nor a file.
    #[error(
        "unknown scenario `{0}`: expected one of {builtin} or a path to a .toml/.json file",
        builtin = crate::Scenario::BUILTIN.join(", ")
    )]
    UnknownScenario(String),
    /// The file could not be read.
    /// (The cause is the error's `source`, printed after it by an error chain.)
    #[error("cannot read {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The text is not valid TOML or JSON, or has the wrong file extension.
    #[error("{0}")]
    Format(String),
    /// The text does not parse.
    #[error("malformed scenario: {0}")]
    Parse(String),
    /// A field has the wrong type or is unknown.
    #[error("field `{field}`: {reason}")]
    Field {
        /// Dotted path of the field.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// A field has a value outside its valid range.
    #[error("invalid `{field}`: {reason}")]
    Invalid {
        /// Dotted path of the field.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// Any of the above, found in a file.
    #[error("{path}: {inner}")]
    InFile {
        /// The file.
        path: String,
        /// The error.
        inner: Box<ConfigError>,
    },
}

impl ConfigError {
    /// An error at a field path, with `describe` giving a one-line message of the inner error.
    pub(crate) fn from_path<E>(e: serde_path_to_error::Error<E>, describe: impl Fn(&E) -> String) -> Self {
        let field = e.path().to_string();
        let reason = describe(e.inner());
        if field == "." || field.is_empty() {
            ConfigError::Parse(reason)
        } else {
            ConfigError::Field { field, reason }
        }
    }

    pub(crate) fn in_file(self, path: &Path) -> Self {
        match self {
            e @ (ConfigError::Io { .. } | ConfigError::Format(_) | ConfigError::InFile { .. }) => e,
            inner => ConfigError::InFile {
                path: path.display().to_string(),
                inner: Box::new(inner),
            },
        }
    }
}

/// Errors of episode generation and stepping.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The scenario is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// No map within the configured free fraction after `max_redraws` tries.
    #[error(
        "no map with a free fraction in [{min}, {max}] after {tries} draws (seed {seed}); widen caves.min_free_fraction/max_free_fraction or change caves.fill_probability"
    )]
    Generation {
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
        /// Draws made.
        tries: usize,
        /// The episode seed.
        seed: u64,
    },
    /// A requested agent position is not a FREE cell.
    #[error("agent position {0} is not a FREE cell of the map")]
    BadAgent(crate::Pos),
    /// A target of a given world is not on a FREE cell of its own.
    #[error("target {0} is not on a FREE cell of its own, away from the agent")]
    BadTarget(crate::Pos),
    /// `step` was called before `reset` or after the episode ended.
    #[error("the episode is over (or was never started): call reset first")]
    EpisodeOver,
}
