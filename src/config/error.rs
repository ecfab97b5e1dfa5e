//! The one error type of loading a pipeline: every variant names the file, and all but `Read`
//! and `Parse` the key path.

/// A configuration error, naming the file, key path, value and allowed range.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{file}: cannot read: {message}")]
    Read { file: String, message: String },
    /// Not TOML at all (a syntax error): no key to name, so the line and column instead.
    #[error("{file}:{line}:{column}: not valid TOML: {message}")]
    Parse {
        file: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// Valid TOML that does not fit the schema: an unknown key, a wrong type, a missing key, a
    /// negative or too-large integer. `message` says what was found and what is allowed.
    #[error("{file}:{line}:{column}: `{key}`: {message}")]
    Schema {
        file: String,
        key: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{file}: `{key}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        file: String,
        key: String,
        value: String,
        allowed: String,
    },
    #[error("{file}: `{key}` = {value} is not allowed: {message}")]
    Invalid {
        file: String,
        key: String,
        value: String,
        message: String,
    },
}
