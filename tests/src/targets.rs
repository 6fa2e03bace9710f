//! The bodies of the fuzz targets, as plain functions: `fuzz/fuzz_targets/*.rs` are thin
//! wrappers around them, and `tests/tests/fuzz_corpus.rs` replays every committed corpus
//! and crash file through the same functions, so `cargo test` alone guards against
//! regressions. Each function panics only when an invariant is broken (a bug), never on
//! bad input.

use std::path::Path;

use arbitrary::{Arbitrary, Unstructured};
use hwirl::folder::CsvFile;
use hwirl::image::{ExportInput, FeatureMatrix, ProjectionData, build_image};
use hwirl::policy::TabularPolicy;
use hwirl_core::highway::{ACTIONS, Action, PAIRS, STATES, State};
use hwirl_core::image::{
    EXAMPLE_SECRET_KEY, MAX_IMAGE_LEN, SigningKey, ValidImage, example_public_key,
};
use hwirl_core::projection::MAX_FEATURES;

pub mod firmware;
pub mod seeds;
pub use firmware::{boot_from_flash, flash_session, frame_decode, smp_packet};

/// A fuzz target: arbitrary bytes in, a panic only on a broken invariant.
pub type Target = fn(&[u8]);

/// Every target by its name in `fuzz/fuzz_targets/`.
pub const TARGETS: [(&str, Target); 9] = [
    ("state_index", state_index),
    ("image_validate", image_validate),
    ("image_roundtrip", image_roundtrip),
    ("csv_readers", csv_readers),
    ("frame_decode", frame_decode),
    ("smp_packet", smp_packet),
    ("boot_from_flash", boot_from_flash),
    ("flash_session", flash_session),
    ("planner", planner),
];

/// Arbitrary bytes -> a state index: `State::from_index` is total and round-trips.
pub fn state_index(data: &[u8]) {
    let mut raw = [0u8; 2];
    for (dst, src) in raw.iter_mut().zip(data) {
        *dst = *src;
    }
    let i = u16::from_le_bytes(raw);
    match State::from_index(i) {
        Some(s) => assert_eq!(s.index(), i),
        None => assert!(usize::from(i) >= STATES),
    }
}

/// Check what a validated image promises: every state has an action below 5, every
/// section lies inside the image, and the image is no longer than the format allows.
fn assert_image_invariants(image: &ValidImage<'_>, len: usize) {
    assert!(len <= MAX_IMAGE_LEN);
    for s in State::all() {
        assert!(image.policy().action(s).index() < ACTIONS as u8);
    }
    let payload = image.payload().len();
    assert!(payload < len && image.header().hashed_len() < len);
    for section in image.sections() {
        let end = section.offset() as usize + section.len() as usize;
        assert!(
            end <= payload,
            "section {section:?} ends at {end} > {payload}"
        );
    }
    if let Some(p) = image.projection() {
        assert!(p.features() >= 1 && p.features() <= MAX_FEATURES);
        let s = State::from_index(0).expect("state 0");
        for a in Action::ALL {
            assert!(p.reward(s, a).is_finite());
        }
    }
    if let Some(r) = image.reward() {
        for s in State::all().step_by(97) {
            assert!(r.reward(s, Action::ALL[0]).is_finite());
        }
    }
}

/// Arbitrary bytes -> image validation, with the example key and without a key: never a
/// panic or a hang, and an accepted image satisfies the invariants.
pub fn image_validate(data: &[u8]) {
    if let Ok(image) = ValidImage::validate(data, &example_public_key()) {
        assert_image_invariants(&image, data.len());
    }
    if let Ok(image) = ValidImage::validate_unauthenticated(data) {
        assert_image_invariants(image.contents(), data.len());
    }
}

/// Structured input -> build an image (policy, header fields, optional projection and
/// reward) -> validate -> the same content, quantized values within their bounds.
pub fn image_roundtrip(data: &[u8]) {
    round_trip(data);
}

/// [`image_roundtrip`], returning whether the input described an image that was built
/// and checked (rather than being refused by the exporter or too short).
pub fn round_trip(data: &[u8]) -> bool {
    let mut u = Unstructured::new(data);
    RoundTrip::arbitrary(&mut u).is_ok_and(|input| input.check())
}

/// The fuzzer's description of an image.
#[derive(Debug)]
struct RoundTrip {
    actions: Vec<Action>,
    sequence: u32,
    style: String,
    fingerprint: [u8; 32],
    projection: Option<ProjectionData>,
    reward: Option<Vec<f64>>,
    /// The reward's discount and form (the reward section's encoding 1), if any.
    origin: Option<hwirl_core::projection::RewardOrigin>,
}

fn small_float(u: &mut Unstructured<'_>) -> arbitrary::Result<f64> {
    // Values of the size training produces, never NaN: an i16 code times a scale.
    Ok(f64::from(i16::arbitrary(u)?) * 10f64.powi(i32::from(u.int_in_range(0u8..=15)?) - 20))
}

impl<'a> Arbitrary<'a> for RoundTrip {
    fn arbitrary(u: &mut Unstructured<'a>) -> arbitrary::Result<Self> {
        let fill = u8::arbitrary(u)? % 5;
        let mut actions = vec![Action::ALL[usize::from(fill)]; STATES];
        for a in actions
            .iter_mut()
            .take(u.arbitrary_len::<u8>()?.min(STATES))
        {
            *a = Action::ALL[usize::from(u8::arbitrary(u)? % 5)];
        }
        let len = u.int_in_range(1usize..=16)?;
        let style: String = (0..len)
            .map(|_| Ok(char::from(u.int_in_range(0x21u8..=0x7e)?)))
            .collect::<arbitrary::Result<_>>()?;
        let projection = if bool::arbitrary(u)? {
            let d = u.int_in_range(1usize..=MAX_FEATURES)?;
            let count = u.int_in_range(1usize..=64)?;
            let mut pairs: Vec<usize> = (0..count)
                .map(|_| u.int_in_range(0..=PAIRS - 1))
                .collect::<arbitrary::Result<_>>()?;
            pairs.sort_unstable();
            pairs.dedup();
            let values = (0..pairs.len() * d)
                .map(|_| small_float(u))
                .collect::<arbitrary::Result<_>>()?;
            let vec = |u: &mut Unstructured<'a>| {
                (0..d)
                    .map(|_| small_float(u))
                    .collect::<arbitrary::Result<Vec<_>>>()
            };
            Some(ProjectionData {
                d,
                e: FeatureMatrix::Sparse { pairs, values },
                ev: vec(u)?.iter().map(|x| x.abs()).collect(),
                mu_e: vec(u)?,
                centre: vec(u)?,
                w: vec(u)?,
                importance: bool::arbitrary(u)?,
                gamma: 0.5 + f64::from(u.int_in_range(0u16..=499)?) / 1000.0,
            })
        } else {
            None
        };
        let reward = if bool::arbitrary(u)? {
            let base = small_float(u)?;
            let mut r = vec![0.0; PAIRS];
            for x in r.iter_mut().step_by(u.int_in_range(1usize..=5000)?) {
                *x = base;
            }
            Some(r)
        } else {
            None
        };
        let sequence = u32::arbitrary(u)?;
        let fingerprint = <[u8; 32]>::arbitrary(u)?;
        // Drawn last, so that inputs written before the origin existed decode as before.
        let origin = if reward.is_some() && bool::arbitrary(u)? {
            use hwirl_core::projection::{RewardForm, RewardOrigin};
            Some(RewardOrigin {
                // 1 - k 2^-20 for k in 0..=2^20: both ends (1 and 0) are refused.
                discount: (1.0 - f64::from(u.int_in_range(0u32..=1 << 20)?) / 1_048_576.0) as f32,
                form: if bool::arbitrary(u)? {
                    RewardForm::Linear
                } else {
                    RewardForm::NonLinear
                },
            })
        } else {
            None
        };
        Ok(RoundTrip {
            actions,
            sequence,
            style,
            fingerprint,
            projection,
            reward,
            origin,
        })
    }
}

impl RoundTrip {
    /// Build, validate and compare; false when the exporter refused the values.
    fn check(&self) -> bool {
        let policy = TabularPolicy::from_actions(self.actions.clone()).expect("5000 actions");
        let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
        let input = ExportInput {
            policy: &policy,
            style: &self.style,
            sequence: self.sequence,
            version: hwirl::core::image::ImageVersion::new(1, 2, 3, self.sequence),
            fingerprint: self.fingerprint,
            projection: self.projection.as_ref(),
            reward: self
                .reward
                .as_deref()
                .map(|values| hwirl::image::RewardData {
                    values,
                    origin: self.origin,
                }),
            traffic: None,
        };
        // The exporter may refuse values it cannot quantize (all-zero features, say): that
        // is a clear error, not a round-trip failure.
        let Ok(exported) = build_image(&input, &key) else {
            return false;
        };
        let image = ValidImage::validate(&exported.bytes, &key.verifying_key())
            .unwrap_or_else(|e| panic!("an exported image does not validate: {e}"));
        assert_image_invariants(&image, exported.bytes.len());
        assert_eq!(image.security_counter(), self.sequence);
        assert_eq!(image.version().build, self.sequence);
        assert_eq!(image.style_name(), self.style);
        assert_eq!(image.fingerprint(), &self.fingerprint);
        for s in State::all() {
            assert_eq!(
                image.policy().action(s),
                self.actions[usize::from(s.index())]
            );
        }
        match (&self.projection, image.projection()) {
            (None, None) => {}
            (Some(p), Some(q)) => {
                assert_eq!(q.features(), p.d);
                let FeatureMatrix::Sparse { pairs, values } = &p.e else {
                    unreachable!("the fuzzer builds sparse matrices")
                };
                for (figures, i) in exported.quantization.features.iter().zip(0..p.d) {
                    for (k, &pair) in pairs.iter().enumerate() {
                        let (s, a) = hwirl_core::highway::pair_from_index(pair).expect("pair");
                        let got = f64::from(q.phi(s, a)[i]);
                        let want = values[k * p.d + i];
                        let slack = figures.bound * (1.0 + 1e-6) + 1e-30 + want.abs() * 1e-6;
                        assert!(
                            (got - want).abs() <= slack,
                            "feature {i} pair {pair}: {got} vs {want}"
                        );
                    }
                }
            }
            (want, got) => panic!(
                "projection: put in {}, got back {}",
                want.is_some(),
                got.is_some()
            ),
        }
        assert_eq!(self.reward.is_some(), image.reward().is_some());
        // An exported origin reads back bit for bit (the exporter refused a bad discount).
        let origin = image.reward().and_then(|r| r.origin());
        assert_eq!(
            origin.map(|o| (o.discount.to_bits(), o.form)),
            self.origin.map(|o| (o.discount.to_bits(), o.form))
        );
        true
    }
}

/// The largest single allocation any host reader may make, whatever its input: the
/// feature matrix at its budget ([`hwirl::io::MAX_PAIR_FEATURES`] `f64`s, 256 MiB). Every
/// other table is smaller (a row start per state-action pair, [`hwirl::folder::MAX_STATES`] of
/// them, is 80 MB), and the text of a fuzz input is far smaller.
pub const READER_ALLOCATION_BUDGET: usize =
    hwirl::io::MAX_PAIR_FEATURES * std::mem::size_of::<f64>();

/// The system allocator, refusing (with a message, then an abort the fuzzer records as a
/// crash) any single allocation above [`READER_ALLOCATION_BUDGET`]: the `csv_readers` fuzz
/// target and the corpus replay run under it (`#[global_allocator]`), so a reader that
/// sizes a table from its input before checking the budget is caught even when the
/// machine could have given it the memory.
pub struct BudgetAllocator;

impl BudgetAllocator {
    fn check(size: usize) {
        if size > READER_ALLOCATION_BUDGET {
            // No allocation here: a fixed message straight to stderr.
            use std::io::Write;
            let _ = std::io::stderr()
                .write_all(b"BudgetAllocator: an allocation above the readers' budget (256 MiB)\n");
            std::process::abort();
        }
    }
}

// SAFETY: every call is passed unchanged to the system allocator, after a size check
// that allocates nothing.
unsafe impl std::alloc::GlobalAlloc for BudgetAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        Self::check(layout.size());
        // SAFETY: the caller's contract, forwarded.
        unsafe { std::alloc::System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: std::alloc::Layout) -> *mut u8 {
        Self::check(layout.size());
        // SAFETY: the caller's contract, forwarded.
        unsafe { std::alloc::System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: the caller's contract, forwarded.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        Self::check(new_size);
        // SAFETY: the caller's contract, forwarded.
        unsafe { std::alloc::System.realloc(ptr, layout, new_size) }
    }
}

/// Arbitrary bytes -> every host file reader (MDP folder files, demonstrations, policy and
/// trajectory CSV, rewards): each returns a value or an error whose message starts with
/// the file's name, and names a line when it has one. A features header of more than 32
/// features is also read for a million state-action pairs, where it breaks the budget of
/// pairs x features and must be refused (the allocation that used to come first aborts
/// under [`BudgetAllocator`]).
pub fn csv_readers(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for (name, result) in reader_results(text) {
        if let Err(e) = result {
            check_reader_error(name, &e);
        }
    }
    // A header too wide for a million pairs, read for a million pairs: refused before the
    // matrix (only such headers, so that ordinary inputs stay fast to fuzz).
    if let Ok(c) = CsvFile::parse(Path::new("features.csv"), text)
        && c.header().len() > 2 + hwirl::io::MAX_PAIR_FEATURES / 1_000_000
    {
        let wide = hwirl::folder::read_features(&c, 1000, 1000);
        match wide {
            Ok(_) => panic!("a header of {} columns fits no budget", c.header().len()),
            Err(e) => check_reader_error("features.csv", &e),
        }
    }
}

/// What a reader's error must say: it starts with the file's name, then `:LINE: ` when it
/// has a line, and it has a problem.
pub fn check_reader_error(name: &str, e: &hwirl::io::InputError) {
    let msg = e.to_string();
    assert!(msg.starts_with(name), "error does not name the file: {msg}");
    if let Some(line) = e.line {
        assert!(msg.starts_with(&format!("{name}:{line}: ")), "{msg}");
    }
    assert!(!e.problem.is_empty(), "{msg}");
}

/// `text` through every host file reader of [`csv_readers`], each result with the name of
/// the file it was read as.
pub fn reader_results(text: &str) -> Vec<(&'static str, Result<(), hwirl::io::InputError>)> {
    let parse = |name: &str| CsvFile::parse(Path::new(name), text);
    let start = CsvFile::parse(Path::new("start.csv"), "state,probability\n0,1\n").expect("start");
    let transitions = CsvFile::parse(
        Path::new("transitions.csv"),
        "state,action,next_state,probability\n0,0,1,1\n0,1,0,1\n1,0,0,1\n1,1,1,1\n",
    )
    .expect("transitions");
    vec![
        (
            "policy.csv",
            parse("policy.csv")
                .and_then(|c| TabularPolicy::from_csv(&c))
                .map(drop),
        ),
        (
            "drive.csv",
            parse("drive.csv")
                .and_then(|c| hwirl::demo::parse_trajectory(&c))
                .map(drop),
        ),
        (
            "transitions.csv",
            parse("transitions.csv")
                .and_then(|c| hwirl::folder::read_mdp(&c, &start))
                .map(drop),
        ),
        (
            "start.csv",
            parse("start.csv")
                .and_then(|c| hwirl::folder::read_mdp(&transitions, &c))
                .map(drop),
        ),
        (
            "features.csv",
            parse("features.csv")
                .and_then(|c| hwirl::folder::read_features(&c, 2, 2))
                .map(drop),
        ),
        (
            "demos.csv",
            parse("demos.csv")
                .and_then(|c| hwirl::folder::read_demonstrations(&c, 7, 3))
                .map(drop),
        ),
        (
            "reward.csv",
            parse("reward.csv")
                .and_then(|c| hwirl::folder::read_reward(&c, 7, 3))
                .map(drop),
        ),
    ]
}

/// Arbitrary traffic, discount and reward section -> the on-board planner: a valid
/// setting plans (a few sweeps, in slices of arbitrary size) without overflow, every value
/// stays within the plan's range, and a policy is published; an invalid one is refused.
pub fn planner(data: &[u8]) {
    use hwirl_core::highway::{LaneTraffic, TrafficModel};
    use hwirl_core::image::{ImageBuilder, QuantizedReward};
    use hwirl_core::planner::{PlanBuffers, PlanConfig, PlanReward, PlanStatus, Planner};
    use hwirl_core::table::PackedPolicy;

    let mut u = Unstructured::new(data);
    let (Ok(p), Ok(v), Ok(gamma), Ok(sweeps), Ok(budget)) = (
        <[f64; 3]>::arbitrary(&mut u),
        <[f64; 3]>::arbitrary(&mut u),
        f32::arbitrary(&mut u),
        u.int_in_range(1u32..=3),
        u.int_in_range(1u32..=5_000),
    ) else {
        return;
    };
    let Ok(traffic) = TrafficModel::new([0, 1, 2].map(|k| LaneTraffic {
        arrival: p[k],
        closing: v[k],
    })) else {
        return;
    };
    // The rest of the input as int16 codes, repeated over the 25000 pairs (the image
    // format keeps codes in -32767..=32767).
    let rest = u.take_rest();
    let codes: Vec<i16> = if rest.len() < 2 {
        vec![0; PAIRS]
    } else {
        rest.chunks_exact(2)
            .map(|c| i16::from_le_bytes([c[0], c[1]]).max(-i16::MAX))
            .cycle()
            .take(PAIRS)
            .collect()
    };
    let policy = PackedPolicy::from_policy(&hwirl_core::style::Style::LM3);
    let mut bytes = vec![0u8; MAX_IMAGE_LEN];
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let n = ImageBuilder::new(&policy)
        .reward(QuantizedReward {
            scale: 1.0,
            values: &codes,
        })
        .write_signed(&mut bytes, &key)
        .expect("a reward section of valid codes builds");
    let image = ValidImage::validate(&bytes[..n], &example_public_key()).expect("it validates");
    let reward = PlanReward::of(&image).expect("the image has a reward");
    let config = PlanConfig::default().with_max_sweeps(sweeps);
    let Ok(mut planner) = Planner::new(&reward, gamma, &traffic, config) else {
        assert!(!(gamma > 0.0 && gamma <= hwirl_core::projection::MAX_DISCOUNT));
        return;
    };
    let mut buffers = Box::new(PlanBuffers::new());
    let mut calls = 0u32;
    let report = loop {
        calls += 1;
        assert!(calls < 100_000, "the plan does not end");
        if let PlanStatus::Done(r) = planner.step(&reward, &mut buffers, budget).unwrap() {
            break r;
        }
    };
    assert!(report.sweeps() >= 1 && report.sweeps() <= sweeps);
    assert!(buffers.policy().is_some());
    let range = planner.value_range();
    assert!(State::all().all(|s| i64::from(buffers.value(s)).abs() <= range));
}

/// The target of that name in [`TARGETS`].
pub fn target(name: &str) -> Option<Target> {
    TARGETS.iter().find(|(n, _)| *n == name).map(|&(_, t)| t)
}

/// The files directly in `dir`, sorted; none when `dir` does not exist.
pub fn files_in(dir: &Path) -> Vec<std::path::PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<_> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
}

/// Feed each of `files` through `target` (named `name`); panics naming the first file that
/// breaks an invariant. Returns the number of files fed.
pub fn replay(name: &str, target: Target, files: &[std::path::PathBuf]) -> usize {
    for path in files {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let outcome = std::panic::catch_unwind(|| target(&bytes));
        assert!(
            outcome.is_ok(),
            "{name}: {} breaks an invariant",
            path.display()
        );
    }
    files.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use hwirl_core::simulator::Rng;

    #[test]
    fn the_round_trip_builds_most_random_inputs_with_and_without_sections() {
        let mut rng = Rng::new(5);
        let mut built = 0;
        for n in 0..200 {
            let len = 64 + n * 20;
            let data: Vec<u8> = (0..len).map(|_| rng.next_u32() as u8).collect();
            if round_trip(&data) {
                built += 1;
            }
        }
        assert!(
            built >= 100,
            "only {built} of 200 random inputs built an image"
        );
    }

    /// Every reader refuses these inputs, and each error names its file (and its line,
    /// where it has one: at least one of them does).
    #[test]
    fn reader_errors_name_the_file() {
        let mut errors = 0;
        let mut with_line = 0;
        for text in [
            "",
            "state,action\n0,9\n",
            "t,lane\n\"unterminated",
            "state,action,next_state,probability\n0,0,x,1\n",
        ] {
            for (name, result) in reader_results(text) {
                let e = result.expect_err(&format!("{name} accepted {text:?}"));
                check_reader_error(name, &e);
                errors += 1;
                with_line += usize::from(e.line.is_some());
            }
            csv_readers(text.as_bytes());
        }
        assert_eq!(errors, 4 * 7);
        assert!(with_line > 0, "no error named a line");
    }

    #[test]
    fn the_image_and_state_targets_refuse_what_they_must() {
        assert!(ValidImage::validate_unauthenticated(&[0xff; 200]).is_err());
        image_validate(&[0xff; 200]);
        // 0x1388 = 5000: one past the last state.
        assert!(State::from_index(0x1388).is_none());
        state_index(&[0x88, 0x13]);
    }
}
