//! Configuration that tells the truth (issue 24 §3), through the `hwirl` binary: the seed
//! is one key, recorded and honoured; `irl` and `sweep` record what they ran with and
//! `--config` of it runs the same again; settings that would fail after the whole run are
//! refused up front; interrupted runs leave no staging folder; messages name what the
//! user typed and what is needed.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::hwirl_in as hwirl;

/// Run hwirl in `dir` (the arguments split at spaces) and insist that it succeeds;
/// return its stdout.
fn ok(dir: &Path, args: &str) -> String {
    let args: Vec<&str> = args.split_whitespace().collect();
    let (success, out, err) = hwirl(dir, &args);
    assert!(success, "hwirl {args:?} failed: {err}");
    out
}

/// Run hwirl in `dir` (the arguments split at spaces), insist that it fails within
/// `seconds` with one line on stderr, and return that line.
fn fails_within(dir: &Path, args: &str, seconds: u64) -> String {
    let args: Vec<&str> = args.split_whitespace().collect();
    let started = Instant::now();
    let (success, out, err) = hwirl(dir, &args);
    assert!(!success, "hwirl {args:?} succeeded: {out}");
    assert!(
        started.elapsed() < Duration::from_secs(seconds),
        "hwirl {args:?} took {:?} to fail",
        started.elapsed()
    );
    assert_eq!(err.trim_end().lines().count(), 1, "hwirl {args:?}: {err}");
    err.trim_end().to_owned()
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display()))
}

/// Regression (issue 24 §3): `irl --seed 5` wrote `seed = 1` into config.toml (and every
/// key of the highway experiment, which irl does not read), so re-running from the file
/// gave other results, and `--set seed=5` was ignored. The seed is one key: the flag, the
/// `--set` and the file give the same run, and config.toml holds only irl's keys. A seed
/// above i64::MAX (half of the derived seeds) is recorded too, as a string of its digits.
#[test]
fn irl_records_and_honours_its_seed_and_writes_only_its_own_keys() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    ok(d, "export-mdp --out hw --demo-style LN");
    let irl = "irl --mdp hw --demos hw/demonstrations.csv --set learn.irl.max_iterations=3";
    ok(d, &format!("{irl} --seed 5 --learner max-margin --out a"));
    let config = read(&d.join("a"), "config.toml");
    assert!(config.contains("seed = 5\n"), "{config}");
    assert!(config.contains("learner = \"max-margin\""), "{config}");
    assert!(config.contains("max_iterations = 3"), "{config}");
    for other in [
        "demo_steps",
        "eval_steps",
        "[traffic]",
        "[start]",
        "test_styles",
        "[output]",
        "[compare]",
    ] {
        assert!(
            !config.contains(other),
            "irl's config.toml holds `{other}`: {config}"
        );
    }
    ok(
        d,
        "irl --mdp hw --demos hw/demonstrations.csv --config a/config.toml --out b",
    );
    ok(
        d,
        &format!("{irl} --set seed=5 --set learner=max-margin --out c"),
    );
    let policy = read(&d.join("a"), "policy.csv");
    assert_eq!(read(&d.join("b"), "policy.csv"), policy);
    assert_eq!(read(&d.join("c"), "policy.csv"), policy);
    assert_eq!(read(&d.join("b"), "config.toml"), config);
    assert_eq!(read(&d.join("c"), "config.toml"), config);

    // A seed TOML cannot hold as an integer, from the flag and from `--set`.
    let big = "14105554300172396554";
    ok(d, &format!("{irl} --seed {big} --out e"));
    let config = read(&d.join("e"), "config.toml");
    assert!(config.contains(&format!("seed = \"{big}\"\n")), "{config}");
    ok(
        d,
        "irl --mdp hw --demos hw/demonstrations.csv --config e/config.toml --out f",
    );
    ok(d, &format!("{irl} --set seed={big} --out g"));
    let policy = read(&d.join("e"), "policy.csv");
    assert_eq!(read(&d.join("f"), "policy.csv"), policy);
    assert_eq!(read(&d.join("g"), "policy.csv"), policy);
    let e = fails_within(d, &format!("{irl} --set seed=-1 --out x"), 10);
    assert!(
        e.contains("--set seed=-1: seed: must be an integer in 0..=18446744073709551615"),
        "{e}"
    );
    assert!(!d.join("x").exists());
}

/// Regression (issue 24 §3): an error of a value given by a command's own flag named
/// `--set KEY=VALUE`, which the user never typed (`reproduce --seed 9223372036854775808`
/// said `--set seed=9223372036854775808: seed: invalid type`); it names the flag, and
/// that seed runs.
#[test]
fn errors_name_the_flag_the_user_typed() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let e = fails_within(d, "train --style LN --gamma 1.5 --out o", 10);
    assert!(
        e.contains("--gamma 1.5: gamma: must be in [0, 1), got 1.5"),
        "{e}"
    );
    assert!(!e.contains("--set"), "{e}");
    let out = ok(
        d,
        "export-mdp --seed 9223372036854775808 --demo-style LN --out m",
    );
    assert!(out.contains("wrote m"), "{out}");
    let config = read(&d.join("m"), "config.toml");
    assert!(
        config.contains("seed = \"9223372036854775808\"\n"),
        "{config}"
    );
    // --gamma takes a negative number without `=`, and the range check refuses it.
    for command in [
        "train --style LN --gamma -0.1 --out o",
        "solve --highway --reward r.csv --gamma -0.1 --out o",
    ] {
        std::fs::write(d.join("r.csv"), "state,action,reward\n0,0,1\n").unwrap();
        let e = fails_within(d, command, 10);
        assert!(e.contains("gamma") && e.contains("-0.1"), "{command}: {e}");
        assert!(!e.contains("unexpected argument"), "{command}: {e}");
    }
    assert!(!d.join("o").exists());
}

/// Regression (issue 24 §3): `sweep`'s config.toml held only the base configuration, so
/// `--config` of it could not run the sweep again; it records the `--vary` axes in a
/// `[sweep]` table, and `sweep --config` of it gives the same cells. Other commands refuse
/// the table (they run no sweep).
#[test]
fn a_sweep_runs_again_from_its_config_toml() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let tiny = "--set demo_steps=300 --set eval_steps=200 --set learn.irl.max_iterations=3";
    ok(
        d,
        &format!("sweep --vary gamma=0.9,0.95 --vary demos_per_style=1 --seeds 1 {tiny} --out a"),
    );
    let config = read(&d.join("a"), "config.toml");
    assert!(config.contains("[[sweep.vary]]"), "{config}");
    assert!(config.contains("key = \"gamma\""), "{config}");
    assert!(config.contains("values = [0.9, 0.95]"), "{config}");
    assert!(config.contains("key = \"demos_per_style\""), "{config}");
    let text = ok(d, "sweep --config a/config.toml --out b");
    assert!(text.contains("(2 cells x 1 seeds"), "{text}");
    assert_eq!(
        read(&d.join("b"), "sweep.csv"),
        read(&d.join("a"), "sweep.csv")
    );
    assert_eq!(read(&d.join("b"), "config.toml"), config);
    // --vary replaces the file's axes.
    let text = ok(d, "sweep --config a/config.toml --vary gamma=0.9 --out c");
    assert!(text.contains("(1 cells x 1 seeds"), "{text}");
    let e = fails_within(d, "reproduce --config a/config.toml --out x", 10);
    assert!(e.contains("a/config.toml:") && e.contains("sweep"), "{e}");
    let e = fails_within(d, "sweep --out x", 10);
    assert!(e.contains("--vary"), "{e}");
    assert!(!d.join("x").exists());
}

/// Regression (issue 24 §3): `test_styles` of 0 or 1 styles passed validation, and the
/// run failed after all its work (an image holds at most 16 abstract features, and the
/// PCA of 18 styles kept 17): it is refused before any work, naming the key; without
/// images it is accepted.
#[test]
fn fewer_than_two_test_styles_are_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    for styles in ["[]", "LM3"] {
        let e = fails_within(
            d,
            &format!("reproduce --set test_styles={styles} --out o"),
            10,
        );
        assert!(
            e.contains(&format!(
                "--set test_styles={styles}: test_styles: must be at least 2 styles while \
                 output.images is on"
            )),
            "{e}"
        );
    }
    std::fs::write(d.join("one.toml"), "test_styles = [\"RM3\"]\n").unwrap();
    let e = fails_within(d, "reproduce --config one.toml --out o", 10);
    assert!(
        e.contains("one.toml:1: test_styles: must be at least 2"),
        "{e}"
    );
    assert!(!d.join("o").exists());
    ok(
        d,
        "export-mdp --set output.images=false --set test_styles=LM3 --out m",
    );
    assert!(read(&d.join("m"), "config.toml").contains("test_styles = [\"LM3\"]"));
}

/// Regression (issue 24 §3): `score` of a policy of another MDP (a generic folder's, 4
/// states) said "4996 of 5000 states have no action", not what is wrong: it needs a
/// highway policy.
#[test]
fn scoring_another_mdps_policy_says_a_highway_policy_is_needed() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::write(d.join("p.csv"), "state,action\n0,1\n1,0\n2,1\n3,0\n").unwrap();
    let e = fails_within(d, "score --policy p.csv --style LM3", 10);
    assert!(
        e.contains("4996 of 5000 states have no action")
            && e.contains("a highway policy is needed"),
        "{e}"
    );
}

/// `bench-scale --max-states` above its largest grid says so on stderr (rather than
/// capping in silence) before its first run; the run is then interrupted.
#[test]
fn bench_scale_says_where_its_grids_end() {
    use std::io::{BufRead, BufReader};
    let tmp = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_hwirl"))
        .current_dir(tmp.path())
        .args([
            "bench-scale",
            "--max-states",
            "5000000",
            "--method",
            "vi",
            "--gamma",
            "0.99",
            "--out",
            "b",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let first = BufReader::new(child.stderr.take().unwrap())
        .lines()
        .next()
        .unwrap()
        .unwrap();
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(
        first,
        "note: --max-states 5000000: the largest gridworld has 1048576 states; running the \
         grids up to it"
    );
}

/// The hidden staging and backup folders in `dir`.
fn staging(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".hwirl-out-") || n.starts_with(".hwirl-old-"))
        .collect()
}

/// Regression (issue 24 §3): a run interrupted by SIGINT or SIGTERM left its hidden
/// `.hwirl-out-*` staging folder beside `--out` (one with a fresh secret key). The binary
/// removes it and dies of the signal; and a run killed outright leaves a folder named
/// after its process, which the next run beside it removes once that process is gone.
#[test]
fn interrupted_runs_leave_no_staging_folder() {
    use std::os::unix::process::ExitStatusExt as _;
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    for (signal, number) in [("INT", 2), ("TERM", 15)] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_hwirl"))
            .current_dir(d)
            .args(["reproduce", "--seeds", "3", "--out", "run/out"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let started = Instant::now();
        while !d.join("run").exists() || staging(&d.join("run")).is_empty() {
            assert!(
                started.elapsed() < Duration::from_secs(60),
                "no staging folder appeared"
            );
            assert!(child.try_wait().unwrap().is_none(), "the run ended early");
            std::thread::sleep(Duration::from_millis(20));
        }
        // Let the run get into its work.
        std::thread::sleep(Duration::from_millis(300));
        let kill = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(kill.success());
        let status = child.wait().unwrap();
        assert_eq!(status.signal(), Some(number), "SIG{signal}: {status:?}");
        assert_eq!(
            staging(&d.join("run")),
            Vec::<String>::new(),
            "SIG{signal} left a staging folder"
        );
        assert!(!d.join("run/out").exists());
    }

    // Left-overs of a process that is gone are removed by the next run beside them; those
    // of a live process (this test's) and of other names stay.
    let mut gone = Command::new("true").spawn().unwrap();
    let pid = gone.id();
    gone.wait().unwrap();
    let parent = d.join("run");
    let dead = parent.join(format!(".hwirl-out-{pid}-abc123"));
    std::fs::create_dir_all(dead.join("keys")).unwrap();
    std::fs::write(dead.join("keys/hwirl.key"), "secret").unwrap();
    let old = parent.join(format!(".hwirl-old-{pid}-def456"));
    std::fs::create_dir_all(&old).unwrap();
    let live = parent.join(format!(".hwirl-out-{}-ghi789", std::process::id()));
    std::fs::create_dir_all(&live).unwrap();
    let other = parent.join(".hwirl-out-nopid");
    std::fs::create_dir_all(&other).unwrap();
    ok(d, "export-mdp --out run/mdp");
    assert!(!dead.exists() && !old.exists(), "{:?}", staging(&parent));
    assert!(live.exists() && other.exists(), "{:?}", staging(&parent));
}
