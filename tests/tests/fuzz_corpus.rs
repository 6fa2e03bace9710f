//! Replays every committed fuzz corpus and crash file through the fuzz targets' own
//! functions, so that `cargo test` alone catches a regression the fuzzer once found.

use std::path::Path;

// The corpus replays under the readers' allocation budget, as the fuzzer runs them.
#[global_allocator]
static BUDGET: hwirl_tests::targets::BudgetAllocator = hwirl_tests::targets::BudgetAllocator;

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
        // A cut before the commit record is complete keeps the old image; right after it
        // the new one is pending and the next boot tests it; a cut in that test boot
        // (the attempt or confirm flag) reverts it.
        let want = if name == "after-commit" { 2 } else { 1 };
        assert_eq!(run.after_cuts, [Some(want)], "{name}");
    }
    // The regression seed: cut after the commit, then an update begun in the test boot is
    // cut while it erases slot A. The test boot was settled first: the new image stays.
    let seed = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/corpus/flash_session/pending-then-update-before-self-test");
    let run = session_run(&std::fs::read(seed).unwrap());
    assert_eq!(run.after_cuts, [Some(2), Some(2)], "{run:?}");
}
