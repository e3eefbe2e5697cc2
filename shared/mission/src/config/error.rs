//! Configuration errors that say where: file, line, column, field.

use std::fmt;
use std::path::{Path, PathBuf};

/// A configuration error located in its file.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The configuration file the error is in.
    pub file: PathBuf,
    /// 1-based line and column; 0 when the error has no place in the file (it cannot be read).
    pub line: usize,
    /// 1-based column; 0 when the error has no place in the file.
    pub column: usize,
    /// Dotted path of the field, e.g. `world.obstacle[2].size`; empty when unknown.
    pub field: String,
    /// What is wrong, in words.
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        if !self.field.is_empty() {
            write!(f, ": field `{}`", self.field)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for ConfigError {}

impl ConfigError {
    /// An error about the file as a whole (missing, unreadable).
    pub fn file(file: &Path, message: impl Into<String>) -> Self {
        ConfigError {
            file: file.to_path_buf(),
            line: 0,
            column: 0,
            field: String::new(),
            message: message.into(),
        }
    }

    /// An error at byte `offset` of `source`; the field is found from the TOML around it.
    pub fn at(file: &Path, source: &str, offset: usize, message: impl Into<String>) -> Self {
        let (line, column) = line_col(source, offset);
        ConfigError {
            file: file.to_path_buf(),
            line,
            column,
            field: field_at(source, offset),
            message: message.into(),
        }
    }

    /// An error about a field found after parsing (a cross-field check): located at the
    /// field's key when it can be found in `source`, else at the file.
    pub fn field(file: &Path, source: &str, field: &str, message: impl Into<String>) -> Self {
        let message = message.into();
        match find_field(source, field) {
            Some(offset) => ConfigError {
                field: field.to_string(),
                ..ConfigError::at(file, source, offset, message)
            },
            None => ConfigError {
                field: field.to_string(),
                ..ConfigError::file(file, message)
            },
        }
    }

    /// Converts a toml error, keeping its span.
    pub fn from_toml(file: &Path, source: &str, e: &toml::de::Error) -> Self {
        let mut message = e.message().trim().to_string();
        if message.is_empty() {
            // Some parse errors carry their text only in the full rendering.
            message = e
                .to_string()
                .lines()
                .rev()
                .map(str::trim)
                .find(|l| !l.is_empty() && !l.starts_with('|') && !l.contains(" | "))
                .unwrap_or("invalid TOML")
                .to_string();
        }
        match e.span() {
            Some(span) => ConfigError::at(file, source, span.start, message),
            None => ConfigError {
                message,
                ..ConfigError::file(file, "")
            },
        }
    }
}

fn line_col(source: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(source.len());
    let before = &source.as_bytes()[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let line_start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |p| p + 1);
    let column = String::from_utf8_lossy(&before[line_start..])
        .chars()
        .count()
        + 1;
    (line, column)
}

/// The dotted field path at `offset`: the enclosing `[table]` / `[[array]]` header (with the
/// array index) and the key on the line, if the line has one.
fn field_at(source: &str, offset: usize) -> String {
    let offset = offset.min(source.len());
    let mut table = String::new();
    let mut counts: std::collections::HashMap<String, usize> = Default::default();
    let mut pos = 0;
    let mut key = String::new();
    for line in source.split_inclusive('\n') {
        let end = pos + line.len();
        let t = line.trim();
        if pos > offset {
            break;
        }
        if let Some(name) = t.strip_prefix("[[").and_then(|r| r.split("]]").next()) {
            let name = name.trim().to_string();
            let n = counts.entry(name.clone()).or_insert(0);
            table = format!("{name}[{n}]");
            *n += 1;
            key.clear();
        } else if let Some(name) = t.strip_prefix('[').and_then(|r| r.split(']').next()) {
            table = name.trim().to_string();
            key.clear();
        } else if let Some((k, _)) = t.split_once('=') {
            if !t.starts_with('#') {
                key = k.trim().trim_matches('"').to_string();
            }
        }
        if offset < end {
            break;
        }
        pos = end;
    }
    match (table.is_empty(), key.is_empty()) {
        (true, _) => key,
        (false, true) => table,
        (false, false) => format!("{table}.{key}"),
    }
}

/// Byte offset of the key of dotted `field` (e.g. `planner.step` or `obstacle[1].size`).
fn find_field(source: &str, field: &str) -> Option<usize> {
    let mut pos = 0;
    let mut found = None;
    for line in source.split_inclusive('\n') {
        if let Some((k, _)) = line.split_once('=') {
            let offset = pos + (line.len() - line.trim_start().len());
            if field_at(source, offset) == field && !k.trim().is_empty() {
                found = Some(offset);
                break;
            }
        }
        pos += line.len();
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRC: &str =
        "seed = 3\n[planner]\nstep = 0.1\n[[obstacle]]\nsize = [1, 2]\n[[obstacle]]\nheight = 4\n";

    #[test]
    fn fields_are_found_with_table_and_index() {
        assert_eq!(field_at(SRC, 2), "seed");
        assert_eq!(field_at(SRC, SRC.find("step").unwrap() + 7), "planner.step");
        assert_eq!(field_at(SRC, SRC.find("size").unwrap()), "obstacle[0].size");
        assert_eq!(
            field_at(SRC, SRC.find("height").unwrap()),
            "obstacle[1].height"
        );
    }

    #[test]
    fn located_errors_print_file_line_col_field() {
        let e = ConfigError::field(Path::new("w.toml"), SRC, "obstacle[1].height", "too tall");
        assert_eq!(
            e.to_string(),
            "w.toml:7:1: field `obstacle[1].height`: too tall"
        );
        assert_eq!(line_col(SRC, 0), (1, 1));
    }
}
