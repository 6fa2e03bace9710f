//! The library's layers, as `host/src/lib.rs` documents them in its "Layers" table: no
//! module uses a module of a later layer (outside its unit tests). The table is read from
//! lib.rs itself, so the documentation and this check cannot drift apart.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

/// Module name -> layer, from the "## Layers" table of lib.rs.
fn layers(lib: &str) -> BTreeMap<String, usize> {
    let table = lib
        .split("//! ## Layers")
        .nth(1)
        .expect("lib.rs has a `## Layers` section");
    let mut out = BTreeMap::new();
    for line in table.lines().take_while(|l| !l.starts_with("//! ##")) {
        let cells: Vec<&str> = line.trim_start_matches("//!").split('|').collect();
        if cells.len() < 4 {
            continue;
        }
        let Ok(layer) = cells[1].trim().parse::<usize>() else {
            continue;
        };
        for module in cells[2].split(',') {
            out.insert(module.trim().trim_matches('`').to_owned(), layer);
        }
    }
    out
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Every `crate::MODULE` a file names in code (not in comments and docs) before its unit
/// tests, with its line.
fn uses_up(src: &str) -> Vec<(usize, String)> {
    let body = src.split("#[cfg(test)]").next().unwrap_or("");
    let mut found = Vec::new();
    for (n, line) in body.lines().enumerate() {
        let mut rest = line.split("//").next().unwrap_or("");
        while let Some(i) = rest.find("crate::") {
            let after = &rest[i + "crate::".len()..];
            let name: String = after
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            found.push((n + 1, name));
            rest = after;
        }
    }
    found
}

/// The violations in the library under `src` with the layers of `lib`.
fn violations(src: &Path, table: &BTreeMap<String, usize>) -> Vec<String> {
    let mut files = Vec::new();
    sources(src, &mut files);
    files.sort();
    let mut bad = Vec::new();
    for file in files {
        let rel = file.strip_prefix(src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_owned();
        if top == "lib" || top == "main" {
            continue;
        }
        let own = *table
            .get(&top)
            .unwrap_or_else(|| panic!("module `{top}` is in no layer of lib.rs's table"));
        for (line, name) in uses_up(&fs::read_to_string(&file).unwrap()) {
            if let Some(&theirs) = table.get(&name)
                && theirs > own
            {
                bad.push(format!(
                    "{}:{line}: `{top}` (layer {own}) uses `{name}` (layer {theirs})",
                    rel.display()
                ));
            }
        }
    }
    bad
}

#[test]
fn no_module_uses_a_later_layer() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let table = layers(&fs::read_to_string(src.join("lib.rs")).unwrap());
    assert!(
        table.len() >= 15 && table["io"] == 0 && table["cli"] > table["report"],
        "the Layers table of lib.rs was not read: {table:?}"
    );
    let bad = violations(&src, &table);
    assert!(
        bad.is_empty(),
        "imports that run up the layers:\n{}",
        bad.join("\n")
    );
}

#[test]
fn an_import_up_the_layers_is_found() {
    let dir = tempfile::tempdir().unwrap();
    fs::create_dir(dir.path().join("io")).unwrap();
    fs::write(dir.path().join("io/files.rs"), "use crate::report::x;\n").unwrap();
    fs::write(
        dir.path().join("report.rs"),
        "use crate::io::y;\n/// Written by [`crate::cli`].\n#[cfg(test)]\nmod tests { use crate::cli::z; }\n",
    )
    .unwrap();
    let table =
        layers("//! ## Layers\n//! | 0 | `io` |\n//! | 1 | `report` |\n//! | 2 | `cli` |\n");
    assert_eq!(
        violations(dir.path(), &table),
        ["io/files.rs:1: `io` (layer 0) uses `report` (layer 1)"]
    );
}
