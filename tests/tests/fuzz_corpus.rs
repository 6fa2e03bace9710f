//! Replays every committed fuzz corpus and crash file through the fuzz targets' own
//! functions, so that `cargo test` alone catches a regression the fuzzer once found.

use std::path::Path;

#[test]
fn every_committed_corpus_and_artifact_passes_its_target() {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz");
    let corpus = hwirl_tests::targets::replay_dir(&fuzz.join("corpus"));
    let artifacts = hwirl_tests::targets::replay_dir(&fuzz.join("artifacts"));
    assert!(
        corpus >= hwirl_tests::targets::TARGETS.len(),
        "only {corpus} corpus files found"
    );
    println!("replayed {corpus} corpus and {artifacts} artifact files");
}
