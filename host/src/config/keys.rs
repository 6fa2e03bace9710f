//! Where a key is in a TOML file: the line of a byte offset, the dotted key a line sets and
//! the line that sets a key, so that an error names both.

/// The 1-based line of byte `offset` of `source`.
pub(super) fn line_of(source: &str, offset: usize) -> usize {
    source
        .get(..offset.min(source.len()))
        .map_or(0, |s| s.matches('\n').count())
        + 1
}

/// The dotted key a line of a TOML file sets: the last `[table]` header above it and the
/// text before its `=` (`None` on a line that sets nothing).
pub(super) fn key_at_line(source: &str, line: usize) -> Option<String> {
    let mut table = String::new();
    for (i, text) in source.lines().enumerate() {
        let text = text.trim();
        if i + 1 == line {
            if text.starts_with('[') {
                return Some(text.trim_matches(['[', ']', ' ']).to_owned());
            }
            let (key, _) = text.split_once('=')?;
            let key = key.trim().trim_matches('"');
            return Some(if table.is_empty() {
                key.to_owned()
            } else {
                format!("{table}.{key}")
            });
        }
        if text.starts_with('[') {
            table = text.trim_matches(['[', ']', ' ']).to_owned();
        }
    }
    None
}

/// The 1-based line that sets dotted `key` in a TOML file, if one does
/// (or, failing that, the line of the table holding it).
pub(super) fn line_of_key(source: &str, key: &str) -> Option<usize> {
    let lines = 1..=source.lines().count();
    let set_by = |line: usize, exact: bool| {
        key_at_line(source, line)
            .is_some_and(|k| k == key || (!exact && key.starts_with(&format!("{k}."))))
    };
    lines
        .clone()
        .find(|&line| set_by(line, true))
        .or_else(|| lines.clone().find(|&line| set_by(line, false)))
}
