//! Replays every committed fuzz corpus and crash file through the fuzz targets' own
//! functions, so that `cargo test` alone catches a regression the fuzzer once found.

use std::path::Path;

// The corpus replays under the readers' allocation budget, as the fuzzer runs them.
#[global_allocator]
static BUDGET: hwirl_tests::targets::BudgetAllocator = hwirl_tests::targets::BudgetAllocator;

/// The `[[bin]]` names of `fuzz/Cargo.toml`, sorted.
fn cargo_fuzz_targets(manifest: &str) -> Vec<String> {
    let mut names = Vec::new();
    let mut in_bin = false;
    for line in manifest.lines().map(str::trim) {
        if line.starts_with('[') {
            in_bin = line == "[[bin]]";
        } else if in_bin && let Some(value) = line.strip_prefix("name") {
            let value = value.trim_start().trim_start_matches('=').trim();
            names.push(value.trim_matches('"').to_owned());
        }
    }
    names.sort();
    names
}

/// Every fuzz target (in `fuzz/Cargo.toml`, `fuzz/fuzz_targets/` and `TARGETS` alike) has
/// a committed corpus folder with files, and every one of them, and every crash file in
/// `fuzz/artifacts/<target>/`, passes through its target.
#[test]
fn every_committed_corpus_and_artifact_passes_its_target() {
    use hwirl_tests::targets::{TARGETS, files_in, replay, target};
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz");
    let manifest = std::fs::read_to_string(fuzz.join("Cargo.toml")).unwrap();
    let declared = cargo_fuzz_targets(&manifest);
    let mut sources: Vec<String> = files_in(&fuzz.join("fuzz_targets"))
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    sources.sort();
    let mut known: Vec<String> = TARGETS.iter().map(|(n, _)| (*n).to_owned()).collect();
    known.sort();
    assert!(!declared.is_empty(), "no [[bin]] in fuzz/Cargo.toml");
    assert_eq!(
        declared, sources,
        "fuzz/Cargo.toml against fuzz/fuzz_targets/"
    );
    assert_eq!(declared, known, "fuzz/Cargo.toml against TARGETS");
    let (mut corpus, mut artifacts) = (0, 0);
    for name in &declared {
        let run = target(name).unwrap();
        let seeds = files_in(&fuzz.join("corpus").join(name));
        assert!(
            !seeds.is_empty(),
            "fuzz/corpus/{name}/ is missing or holds no seed file"
        );
        corpus += replay(name, run, &seeds);
        artifacts += replay(name, run, &files_in(&fuzz.join("artifacts").join(name)));
    }
    // Nothing in a folder no target replays.
    for folder in ["corpus", "artifacts"] {
        if let Ok(entries) = std::fs::read_dir(fuzz.join(folder)) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                assert!(
                    declared.contains(&name),
                    "fuzz/{folder}/{name} belongs to no fuzz target"
                );
            }
        }
    }
    println!("replayed {corpus} corpus and {artifacts} artifact files");
}

/// Regenerates the firmware targets' seed corpus (not run
/// by default): `cargo test -p hwirl-tests --test fuzz_corpus -- --ignored
/// write_the_firmware_seed_corpus`.
#[test]
#[ignore = "writes fuzz/corpus/; run by hand after a protocol or layout change"]
fn write_the_firmware_seed_corpus() {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz");
    hwirl_tests::targets::seeds::write_seeds(&fuzz.join("corpus"));
}

#[test]
fn the_committed_firmware_seeds_are_the_ones_the_generator_builds() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus");
    for seed in hwirl_tests::targets::seeds::built_seeds() {
        let path = corpus.join(seed.target).join(&seed.name);
        let committed = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            committed == seed.bytes,
            "{} is stale: regenerate the seeds (see tests/src/targets/seeds.rs)",
            path.display()
        );
    }
}

#[test]
fn the_recorded_update_seeds_still_update_the_firmware() {
    use hwirl::core::wire::Boot;
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus/frame_decode");
    for (name, booted) in [
        ("update-onto-erased", 2),
        ("update-onto-old-varied-chunks", 2),
        ("update-write-size-8-erased-00", 2),
        ("stale-update", 2),
        ("smpmgr-session-as-serial", 2),
    ] {
        let bytes = std::fs::read(corpus.join(name)).unwrap();
        let run = hwirl_tests::targets::firmware::frame_run(&bytes);
        assert!(run.requests >= 3, "{name}: {run:?}");
        assert_eq!(
            run.requests, run.frames,
            "{name}: a recorded frame is damaged"
        );
        assert!(
            matches!(run.booted, Boot::Image { sequence, confirmed: true, .. } if sequence == booted),
            "{name}: {run:?}"
        );
    }
}

#[test]
fn the_cut_session_seeds_cut_where_they_say() {
    use hwirl_tests::targets::firmware::{Model, Op, Which, session_input, session_run};
    use hwirl_tests::targets::seeds::CUT_POINTS;
    let m4 = Model::from_bits(1);
    let uncut = session_run(&session_input(m4, true, None, &[Op::Update(Which::New)]));
    assert_eq!(uncut.cuts, 0);
    for (name, cut) in CUT_POINTS {
        let run = session_run(&session_input(
            m4,
            true,
            Some(cut),
            &[Op::Update(Which::New)],
        ));
        assert_eq!(run.cuts, 1, "{name}");
        // A cut before the test flag keeps the old image (right after the commit record
        // the new one is only staged); during or after the test flag it is pending and the
        // next boot tests it; a cut in that test boot (the attempt flag, the confirm flag
        // before it is whole) reverts it; once the confirm flag is whole (the counter's
        // raise) the new image boots confirmed.
        let new = ["test-torn", "counter-erase", "counter-torn"];
        let want = if new.contains(&name) { 2 } else { 1 };
        assert_eq!(run.after_cuts, [Some(want)], "{name}");
    }
    // The regression seed: cut in the test flag, then an update begun in the test boot is
    // cut while it erases slot A. The test boot was settled first: the new image stays.
    let seed = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/corpus/flash_session/pending-then-update-before-self-test");
    let run = session_run(&std::fs::read(seed).unwrap());
    assert_eq!(run.after_cuts, [Some(2), Some(2)], "{run:?}");
}
