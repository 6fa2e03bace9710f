//! The documents name only what is there: every relative path that README.md and
//! BENCHMARKS.md link to (`](path)`) or name in backticks (`host/src/...`, `docs/...`)
//! exists in the repository.

use std::path::Path;

/// The repository's top folders and files a backticked path may start with.
const ROOTS: [&str; 9] = [
    "core/",
    "host/",
    "cli/",
    "firmware-sim/",
    "tests/",
    "fuzz/",
    "docs/",
    ".ci/",
    "Cargo.toml",
];

/// Paths the documents name that a tool makes when it needs them, so none is committed:
/// cargo-fuzz writes a crash into `fuzz/artifacts/<target>/` (and `cargo test` replays any
/// there).
const MADE_BY_TOOLS: [&str; 1] = ["fuzz/artifacts/"];

/// The relative paths `text` names: link targets (without `#anchors`; web addresses and
/// anchors alone skipped) and the words of inline code that start with a repository root.
/// A path is cut at its first placeholder (`<target>`, `{a,b}`, `*`, `$`), so what is
/// checked is the folder before it.
fn named_paths(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        let end = rest.find(')').unwrap_or(rest.len());
        let target = rest[..end].split('#').next().unwrap_or("").trim();
        if !target.is_empty() && !target.contains("://") && !target.starts_with("mailto:") {
            out.push(target.to_owned());
        }
    }
    // Inline code: the text between single backticks (which may span a line break),
    // outside fenced blocks.
    let mut in_fence = false;
    let mut prose = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
        } else if !in_fence {
            prose.push_str(line);
            prose.push('\n');
        }
    }
    for span in prose.split('`').skip(1).step_by(2) {
        for word in span.split_whitespace() {
            let word = word.trim_end_matches([',', '.', ';', ')', ':']);
            if !ROOTS.iter().any(|r| word.starts_with(r)) {
                continue;
            }
            let cut = word.find(['<', '{', '*', '$']).unwrap_or(word.len());
            // `file.rs:123` names a line of the file.
            let path = word[..cut].split(':').next().unwrap_or("");
            if !path.is_empty() {
                out.push(path.to_owned());
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

#[test]
fn every_path_the_readme_and_benchmarks_name_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut missing = Vec::new();
    let mut checked = 0;
    for doc in ["README.md", "BENCHMARKS.md"] {
        let text = std::fs::read_to_string(root.join(doc)).unwrap();
        for path in named_paths(&text) {
            checked += 1;
            if !root.join(&path).exists() && !MADE_BY_TOOLS.contains(&path.as_str()) {
                missing.push(format!("{doc}: {path}"));
            }
        }
    }
    assert!(
        checked > 20,
        "only {checked} paths found: is the parser broken?"
    );
    assert!(
        missing.is_empty(),
        "paths named in the documents that do not exist:\n{}",
        missing.join("\n")
    );
}

#[test]
fn the_parser_finds_links_code_paths_and_cuts_placeholders() {
    let text = "see [the sweeps](docs/sweeps/) and [settings](#settings), \
                [web](https://example.invalid/x); `host/src/lib.rs:12`, \
                `cargo test -p hwirl --test fuzz_corpus`, `fuzz/corpus/<target>/`, \
                `out/table2.csv`\n```sh\ncat core/nothing.rs\n```\n";
    assert_eq!(
        named_paths(text),
        ["docs/sweeps/", "fuzz/corpus/", "host/src/lib.rs"]
    );
}
