//! Where a parse error is: the key path and line a TOML error span points at.

/// The dotted key at a parse error's position: the table header above it and the key on its line.
pub(super) fn key_at(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    let Some(span) = span else {
        return "(document)".into();
    };
    let before = &text[..span.start.min(text.len())];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[line_start..]
        .find('\n')
        .map_or(text.len(), |i| line_start + i);
    let line = &text[line_start..line_end];
    let headers: Vec<&str> = before[..line_start]
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with('['))
        .collect();
    // `[[faults]]` is an array of tables: name the entry, `faults[k]`.
    let table = headers.last().map(|h| {
        let name = h.trim_matches(|c| c == '[' || c == ']').trim();
        if h.starts_with("[[") {
            format!("{name}[{}]", headers.iter().filter(|g| *g == h).count() - 1)
        } else {
            name.to_string()
        }
    });
    let key = line
        .split_once('=')
        .map(|(k, _)| k.trim().to_string())
        .filter(|k| !k.is_empty());
    // A line with no key to name (a syntax error, say) is named by its number.
    let number = before.matches('\n').count() + 1;
    match (table, key) {
        (Some(t), Some(k)) => format!("{t}.{k}"),
        (None, Some(k)) => k,
        (Some(t), None) => format!("{t} (line {number})"),
        (None, None) => format!("line {number}"),
    }
}
