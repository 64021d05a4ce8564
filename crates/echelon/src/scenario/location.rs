//! Where a parse error is: the key path and line a TOML error span points at.
//!
//! The span is looked up in the document's own parse tree, which keeps the span of every key,
//! value and table header, rather than guessed from the text around it. Text alone cannot tell
//! which table a line belongs to: a header names its own table, not the one above it; the entries
//! of `[[faults]]` are counted per parent; a line of a multi-line array may start with `[`; a
//! header may carry a comment; a key may sit inside an inline table.

use std::cmp::Reverse;
use std::ops::Range;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// Every key and value of a document, and every table header, with the path that names it.
#[derive(Default)]
struct Tree {
    /// `(path, span)` of each key and each value: `swarm.spawn.min`, `faults[2]`, ...
    nodes: Vec<(String, Range<usize>)>,
    /// `(path, span)` of each `[table]` or `[[array]]` header, by the table it opens.
    headers: Vec<(String, Range<usize>)>,
}

impl Tree {
    fn table(&mut self, text: &str, table: &DeTable, path: &str) {
        for (key, value) in table {
            let path = if path.is_empty() {
                key.get_ref().to_string()
            } else {
                format!("{path}.{}", key.get_ref())
            };
            self.nodes.push((path.clone(), key.span()));
            self.value(text, value, path);
        }
    }

    fn value(&mut self, text: &str, value: &Spanned<DeValue>, path: String) {
        let span = value.span();
        match value.get_ref() {
            DeValue::Table(t) => {
                self.table(text, t, &path);
                // A table opened by a header is spanned by it; an inline one starts with `{`
                // and an implicit one (`[a.b]` makes `a`) is spanned by its key.
                match text.get(span.clone()) {
                    // An unclosed header swallows the lines after it when the parser recovers:
                    // it says nothing of where the error is.
                    Some(s) if s.starts_with('[') && s.contains('\n') => return,
                    Some(s) if s.starts_with('[') => {
                        self.headers.push((path.clone(), span.clone()))
                    }
                    _ => {}
                }
            }
            DeValue::Array(a) => {
                for (k, v) in a.iter().enumerate() {
                    self.value(text, v, format!("{path}[{k}]"));
                }
            }
            _ => {}
        }
        self.nodes.push((path, span));
    }
}

/// The dotted key at a parse error's position, with the line when it is a table header.
///
/// The key or value the span starts in names it (`params.lamda`, `swarm.spawn.mux`,
/// `faults[1].at`); an error at a header, such as an unknown table, names that table and its
/// line (`vehicle (line 48)`). Where the tree has nothing (a syntax error), the table whose
/// header is above the position and the key on its line name it, or the line alone.
pub(super) fn key_at(text: &str, span: Option<Range<usize>>) -> String {
    let Some(span) = span else {
        return "(document)".into();
    };
    let mut pos = span.start.min(text.len());
    while !text.is_char_boundary(pos) {
        pos -= 1;
    }
    // A syntax error leaves a partial tree; what it holds still names the tables above.
    let (root, _) = DeTable::parse_recoverable(text);
    let mut tree = Tree::default();
    tree.table(text, root.get_ref(), "");

    let before = &text[..pos];
    let number = before.matches('\n').count() + 1;
    let header = tree
        .headers
        .iter()
        .filter(|(_, s)| s.start <= pos)
        .max_by_key(|(_, s)| s.start);
    let on_header = header.is_some_and(|(_, s)| pos < s.end);
    // The innermost node: the shortest span, then the longest path (`faults[0]` rather than
    // `faults` for the first `[[faults]]` header, which spans both).
    let node = tree
        .nodes
        .iter()
        .filter(|(_, s)| s.contains(&pos))
        .min_by_key(|(p, s)| (s.len(), Reverse(p.len())));
    match node {
        Some((path, _)) if on_header => return format!("{path} (line {number})"),
        Some((path, _)) => return path.clone(),
        None => {}
    }

    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[line_start..]
        .find('\n')
        .map_or(text.len(), |i| line_start + i);
    let line = &text[line_start..line_end];
    let table = header.map(|(path, _)| path.clone());
    let key = line
        .split_once('=')
        .map(|(k, _)| k.trim().to_string())
        .filter(|k| !k.is_empty());
    // A line with no key to name (a syntax error, say) is named by its number.
    match (table, key) {
        (Some(t), Some(k)) => format!("{t}.{k}"),
        (None, Some(k)) => k,
        (Some(t), None) => format!("{t} (line {number})"),
        (None, None) => format!("line {number}"),
    }
}
