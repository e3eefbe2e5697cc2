//! `oats schema python|c|json [--out FILE]`: the wire contract for nodes in other languages,
//! generated from the topic table and the declared layouts: for every topic its service name,
//! iceoryx2 type name, size and alignment, and each field with its type, offset and unit.
//! Every file carries the contract version and the layout's hash; the run folder of every
//! mission records the same contract (`config/schema.json`), so a node can refuse a mesh whose
//! layout differs from the one it was generated for.

mod c;
mod contract;
mod docs;
mod python;

pub use contract::Contract;

use crate::sys::exit::Failure;
use clap::{Args, ValueEnum};
use contract::FieldDoc;
use std::io::Write;
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Language {
    /// A module of ctypes.Structure classes for iceoryx2's Python bindings
    Python,
    /// A C11/C++ header of structs with static assertions on every offset
    C,
    /// A machine-readable description of every topic, struct, field and code
    Json,
}

#[derive(Args)]
pub struct SchemaArgs {
    /// What to write
    language: Language,
    /// Write to this file (whole or not at all) instead of standard output
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(a: SchemaArgs) -> Result<(), Failure> {
    let contract = Contract::current();
    let text = match a.language {
        Language::Python => python::module(&contract),
        Language::C => c::header(&contract),
        Language::Json => json(&contract),
    };
    match a.out {
        None => {
            let mut stdout = std::io::stdout().lock();
            stdout
                .write_all(text.as_bytes())
                .map_err(|e| Failure::runtime(format!("standard output: {e}")))
        }
        Some(path) => write_whole(&path, &text),
    }
}

/// The contract as pretty JSON (`oats schema json`, the run folder's `config/schema.json`).
pub fn json(c: &Contract) -> String {
    let mut text = serde_json::to_string_pretty(c).expect("the contract serialises");
    text.push('\n');
    text
}

fn write_whole(path: &std::path::Path, text: &str) -> Result<(), Failure> {
    let failed = |e: std::io::Error| Failure::runtime(format!("{}: {e}", path.display()));
    let (whole, mut file) = crate::sys::output_file::Whole::create(path).map_err(failed)?;
    file.write_all(text.as_bytes()).map_err(failed)?;
    file.sync_all().map_err(failed)?;
    whole.commit().map_err(failed)
}

/// Unit, code table and doc of a field, for its comment in generated code.
fn field_note(f: &FieldDoc) -> String {
    let mut parts = Vec::new();
    if !f.unit.is_empty() {
        parts.push(format!("[{}]", f.unit));
    }
    if let Some(codes) = f.codes {
        parts.push(format!("({codes} code)"));
    }
    if !f.doc.is_empty() {
        parts.push(f.doc.clone());
    }
    parts.join(" ")
}

/// `WarmingUp` → `WARMING_UP`, for constants.
fn upper_snake(name: &str) -> String {
    let mut out = String::new();
    for (i, ch) in name.chars().enumerate() {
        if ch.is_uppercase() && i > 0 {
            out.push('_');
        }
        out.extend(ch.to_uppercase());
    }
    out
}

/// The words of `text` in lines of at most `width` characters.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = vec![String::new()];
    for word in text.split_whitespace() {
        let line = lines.last_mut().expect("one line");
        if !line.is_empty() && line.len() + 1 + word.len() > width {
            lines.push(word.to_string());
        } else {
            if !line.is_empty() {
                line.push(' ');
            }
            line.push_str(word);
        }
    }
    lines
}

impl crate::Run for SchemaArgs {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Words no C, C++ or Python identifier may be (a field named `unsigned` broke the
    /// header), and `type_name`, which a field would shadow in the generated classes.
    const RESERVED: &[&str] = &[
        "type_name",
        "concept",
        "constexpr",
        "decltype",
        "export",
        "noexcept",
        "nullptr",
        "requires",
        "static_assert",
        "thread_local",
        "char8_t",
        "char16_t",
        "char32_t",
        "alignas",
        "alignof",
        "and",
        "as",
        "assert",
        "async",
        "auto",
        "await",
        "bool",
        "break",
        "case",
        "catch",
        "char",
        "class",
        "const",
        "continue",
        "def",
        "default",
        "del",
        "delete",
        "do",
        "double",
        "elif",
        "else",
        "enum",
        "except",
        "explicit",
        "extern",
        "false",
        "False",
        "finally",
        "float",
        "for",
        "friend",
        "from",
        "global",
        "goto",
        "if",
        "import",
        "in",
        "inline",
        "int",
        "is",
        "lambda",
        "long",
        "mutable",
        "namespace",
        "new",
        "None",
        "nonlocal",
        "not",
        "operator",
        "or",
        "pass",
        "private",
        "protected",
        "public",
        "raise",
        "register",
        "restrict",
        "return",
        "short",
        "signed",
        "sizeof",
        "static",
        "struct",
        "switch",
        "template",
        "this",
        "throw",
        "true",
        "True",
        "try",
        "typedef",
        "typename",
        "union",
        "unsigned",
        "using",
        "virtual",
        "void",
        "volatile",
        "while",
        "with",
        "yield",
    ];

    #[test]
    fn no_name_is_a_reserved_word_of_c_cpp_or_python_and_top_level_names_are_unique() {
        let c = Contract::current();
        for s in &c.structs {
            assert!(!RESERVED.contains(&s.name), "struct {}", s.name);
            for f in &s.fields {
                assert!(!RESERVED.contains(&f.name), "{}.{}", s.name, f.name);
            }
        }
        for t in &c.codes {
            assert!(!RESERVED.contains(&t.name), "codes {}", t.name);
            for v in &t.values {
                // Generated as constants: `None` is `NONE` in Python and `OATS_…_NONE` in C.
                let constant = upper_snake(v.variant);
                assert!(
                    constant
                        .chars()
                        .all(|ch| ch.is_ascii_uppercase() || ch.is_ascii_digit() || ch == '_'),
                    "{constant}"
                );
            }
        }
        // Structs and code tables share C's tag namespace and Python's module namespace.
        let mut names: Vec<&str> = c.structs.iter().map(|s| s.name).collect();
        names.extend(c.codes.iter().map(|t| t.name));
        names.extend(["Topic", "TOPICS", "LayoutMismatch"]);
        let mut unique = names.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), names.len(), "{names:?}");
    }

    #[test]
    fn wrapped_lines_keep_every_word_within_the_width() {
        let text = "one two three four five six seven";
        let lines = wrap(text, 10);
        assert!(lines.iter().all(|l| l.len() <= 10), "{lines:?}");
        assert_eq!(lines.join(" "), text);
    }
}
