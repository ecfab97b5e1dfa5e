//! Parsing a pipeline file into the schema, with syntax and schema errors located.
//!
//! A syntax error (not TOML at all) has no key, so it is named by line and column. A schema error
//! (an unknown key, a wrong type, a missing key, a negative or too-large integer) is named by the
//! key path the deserializer was inside when it failed, as `serde_path_to_error` tracks it while
//! wrapping the toml deserializer: the path never depends on the wording of the toml crate's
//! messages. The toml crate supplies only the message and the byte span (for line:column).

use serde_path_to_error::Segment;

use super::error::ConfigError;
use super::schema::PipelineFile;

/// The key named when an error is about the document as a whole.
const TOP_LEVEL: &str = "(top level)";
/// Longest offending text quoted after a message that does not quote it (bytes).
const MAX_QUOTED_LEN: usize = 80;

/// Parse `text` into the schema; `source_name` names the file in errors.
pub(super) fn parse(text: &str, source_name: &str) -> Result<PipelineFile, ConfigError> {
    let document = toml::Deserializer::parse(text).map_err(|e| {
        let (line, column, message) = locate(text, &e);
        ConfigError::Parse {
            file: source_name.to_string(),
            line,
            column,
            message,
        }
    })?;
    serde_path_to_error::deserialize(document).map_err(|e| {
        let (line, column, message) = locate(text, e.inner());
        let mut key = key_path(e.path());
        // A missing key fails in the table that lacks it: name the key itself. The wording is
        // serde's own `de::Error::missing_field`, which the toml crate does not override.
        if let Some(rest) = message.strip_prefix("missing field `") {
            if let Some(field) = rest.split('`').next() {
                push_key(&mut key, field);
            }
        }
        if key.is_empty() {
            key = TOP_LEVEL.into();
        }
        ConfigError::Schema {
            file: source_name.to_string(),
            key,
            line,
            column,
            message,
        }
    })
}

/// Line, column and message of a toml error, the message completed where toml leaves out what
/// was found or what is allowed.
fn locate(text: &str, e: &toml::de::Error) -> (usize, usize, String) {
    let span = e.span().unwrap_or(0..0);
    let (line, column) = line_column(text, span.start);
    let mut message = e.message().trim().to_string();
    // Say what was found when toml does not (e.g. `1e400`: "floating-point number overflowed").
    if let Some(found) = text.get(span).map(str::trim) {
        if !found.is_empty()
            && found.len() <= MAX_QUOTED_LEN
            && !found.contains('\n')
            && !message.contains(found)
        {
            message.push_str(&format!(" (found `{found}`)"));
        }
    }
    for (ty, max) in [("u64", u64::MAX), ("u32", u32::MAX as u64)] {
        if message.contains(&format!("expected {ty}")) {
            message.push_str(&format!("; allowed a whole number in [0, {max}]"));
        }
    }
    if message.starts_with("floating-point number overflowed") {
        message.push_str("; allowed a finite number");
    }
    (line, column, message)
}

/// `cases[2].slope_sigma` from the deserializer's path.
fn key_path(path: &serde_path_to_error::Path) -> String {
    let mut key = String::new();
    for segment in path {
        match segment {
            Segment::Seq { index } => key.push_str(&format!("[{index}]")),
            Segment::Map { key: k } => push_key(&mut key, k),
            Segment::Enum { variant } => push_key(&mut key, variant),
            Segment::Unknown => {}
        }
    }
    key
}

/// 1-based line and column (in characters) of byte offset `at`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let before = text.get(..at).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

fn push_key(path: &mut String, key: &str) {
    if !path.is_empty() {
        path.push('.');
    }
    path.push_str(key);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema_key(text: &str) -> String {
        match parse(text, "t.toml") {
            Err(ConfigError::Schema { key, .. }) => key,
            other => panic!("expected a schema error, got {other:?}"),
        }
    }

    #[test]
    fn keys_and_indices_of_nested_values_are_named() {
        let cases =
            "name = \"x\"\n[[cases]]\nname = \"a\"\nimpact_speed_mps = 1.0\npeakedness_n = 2.0\n";
        assert_eq!(
            schema_key(&format!(
                "{cases}[[cases]]\nname = \"b\"\nimpact_speed_mps = \"fast\"\n"
            )),
            "cases[1].impact_speed_mps"
        );
        assert_eq!(
            schema_key("name = \"x\"\n[outputs.mcap]\ncolour = 1\n"),
            "outputs.mcap.colour"
        );
        assert_eq!(
            schema_key("name = \"x\"\ndepths_m = [1.0, \"2\"]\n"),
            "depths_m[1]"
        );
        assert_eq!(
            schema_key(&format!(
                "{cases}[[cases]]\nname = \"b\"\npeakedness_n = 2.0\n"
            )),
            "cases[1].impact_speed_mps"
        );
        assert_eq!(schema_key("seed = 1\n"), "name");
        assert_eq!(schema_key("name = 1\n"), "name");
    }

    #[test]
    fn syntax_errors_are_located_by_line_and_column() {
        match parse("name = \"x\"\nseed = = 1\n", "t.toml") {
            Err(ConfigError::Parse { line, column, .. }) => assert_eq!((line, column), (2, 8)),
            other => panic!("expected a syntax error, got {other:?}"),
        }
    }
}
