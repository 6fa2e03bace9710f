//! Regression tests of issue 15's findings, through the `hwirl` binary where each was
//! seen: inputs bounded before they are allocated, outputs never over their inputs or a
//! secret key and written as a set, messages escaped and each I/O error said once.

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn run_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hwirl"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run hwirl")
}

/// Run hwirl in `dir`, expect exit status `code` and one line on stderr containing every
/// fragment; return the line.
fn fails(dir: &Path, args: &[&str], code: i32, fragments: &[&str]) -> String {
    let out = run_in(dir, args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "hwirl {args:?}: {err}");
    assert_eq!(
        err.lines().count(),
        1,
        "hwirl {args:?}: not one line:\n{err}"
    );
    for f in fragments {
        assert!(err.contains(f), "hwirl {args:?}: `{err}` lacks `{f}`");
    }
    err
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|d| {
            d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

#[test]
fn export_never_writes_over_its_key_its_policy_or_any_secret_key() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    assert!(run_in(d, &["keygen", "--out", "victim"]).status.success());
    let key = std::fs::read(d.join("victim/hwirl.key")).unwrap();
    fails(
        d,
        &[
            "export",
            "--key",
            "victim/hwirl.key",
            "--rules",
            "LM3",
            "--seq",
            "1",
            "--out",
            "victim/hwirl.key",
        ],
        1,
        &["victim/hwirl.key", "refusing to overwrite"],
    );
    // Another secret key, not this command's input, is not overwritten either.
    std::fs::copy(d.join("victim/hwirl.key"), d.join("other.key")).unwrap();
    fails(
        d,
        &[
            "export",
            "--key",
            "victim/hwirl.key",
            "--rules",
            "LM3",
            "--seq",
            "1",
            "--out",
            "other.key",
        ],
        1,
        &["other.key", "secret key", "refusing to overwrite"],
    );
    assert_eq!(std::fs::read(d.join("victim/hwirl.key")).unwrap(), key);
    assert_eq!(std::fs::read(d.join("other.key")).unwrap(), key);
    // Nor its policy.
    assert!(
        run_in(d, &["train", "--style", "LM3", "--out", "t"])
            .status
            .success()
    );
    let policy = std::fs::read(d.join("t/policy.csv")).unwrap();
    fails(
        d,
        &[
            "export",
            "--key",
            "victim/hwirl.key",
            "--policy",
            "t/policy.csv",
            "--seq",
            "1",
            "--out",
            "t/policy.csv",
        ],
        1,
        &["t/policy.csv", "input of this command"],
    );
    assert_eq!(std::fs::read(d.join("t/policy.csv")).unwrap(), policy);
}

#[test]
fn solve_and_irl_never_write_over_the_mdp_folder_files() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let m = d.join("m");
    std::fs::create_dir(&m).unwrap();
    std::fs::write(
        m.join("transitions.csv"),
        "state,action,next_state,probability\n0,0,0,1\n0,1,1,1\n1,0,1,1\n1,1,0,1\n",
    )
    .unwrap();
    std::fs::write(m.join("start.csv"), "state,probability\n0,1\n").unwrap();
    std::fs::write(m.join("features.csv"), "state,f0\n0,1\n1,0\n").unwrap();
    // The reward is called policy.csv and sits in the output folder.
    std::fs::write(m.join("policy.csv"), "state,action,reward\n0,0,1\n").unwrap();
    fails(
        d,
        &[
            "solve",
            "--mdp",
            "m",
            "--reward",
            "m/policy.csv",
            "--out",
            "m",
        ],
        1,
        &["m/policy.csv", "input of this command"],
    );
    assert_eq!(
        std::fs::read_to_string(m.join("policy.csv")).unwrap(),
        "state,action,reward\n0,0,1\n"
    );
    assert_eq!(
        files_in(&m),
        ["features.csv", "policy.csv", "start.csv", "transitions.csv"]
    );
}

/// Valid transitions of `states` states with one action (each state stays put).
fn identity_mdp(dir: &Path, states: usize) {
    use std::fmt::Write as _;
    std::fs::create_dir_all(dir).unwrap();
    let mut t = String::from("state,action,next_state,probability\n");
    for s in 0..states {
        writeln!(t, "{s},0,{s},1").unwrap();
    }
    std::fs::write(dir.join("transitions.csv"), t).unwrap();
    std::fs::write(dir.join("start.csv"), "state,probability\n0,1\n").unwrap();
}

#[test]
fn a_features_header_too_wide_for_the_states_is_refused_before_the_matrix() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    // 100,000 states x 100,000 features: 80 GB of f64 asked for before any row was read.
    identity_mdp(&d.join("m"), 100_000);
    let header: Vec<String> = (0..100_000).map(|i| format!("f{i}")).collect();
    std::fs::write(
        d.join("m/features.csv"),
        format!("state,{}\n", header.join(",")),
    )
    .unwrap();
    std::fs::write(d.join("r.csv"), "state,action,reward\n0,0,1\n").unwrap();
    fails(
        d,
        &["solve", "--mdp", "m", "--reward", "r.csv", "--out", "s"],
        1,
        &[
            "m/features.csv:1:",
            "100000 features x 100000 state-action pairs",
            "limit of 33554432",
        ],
    );
    assert!(!d.join("s").exists());
}

#[test]
fn image_readers_check_the_size_before_reading() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    // A sparse 1 GB file costs no disk; read whole it cost 1 GB of memory.
    let big = std::fs::File::create(d.join("big.hwi")).unwrap();
    big.set_len(1 << 30).unwrap();
    let limit = format!(
        "more than the limit of {} bytes",
        hwirl::core::image::MAX_IMAGE_LEN
    );
    for args in [
        &["inspect", "big.hwi"][..],
        &["flash", "big.hwi", "--udp", "127.0.0.1:9"],
        &["drive", "--image", "big.hwi"],
        &["watch", "--image", "big.hwi"],
    ] {
        let start = Instant::now();
        fails(d, args, 1, &["big.hwi: 1073741824 bytes is ", &limit]);
        assert!(start.elapsed() < Duration::from_secs(10), "{args:?}");
    }
    // `/dev/zero` never ends: it is refused without being read.
    fails(
        d,
        &["inspect", "/dev/zero"],
        1,
        &["/dev/zero: cannot read: a device, not a regular file"],
    );
}

/// The memory half (a drive of the largest length holds no trajectory) is measured where
/// a child's peak memory can be: `a_drive_of_the_largest_length_holds_no_trajectory` in
/// `tests/tests/bad_inputs.rs`.
#[test]
fn drive_lengths_are_bounded() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    // It asked for 51 GB.
    fails(
        d,
        &["drive", "--style", "LM3", "--steps", "4294967295"],
        2,
        &["--steps", "4294967295 steps is outside 1..=5000000"],
    );
    fails(
        d,
        &["drive", "--style", "LM3", "--steps", "5000001"],
        2,
        &["--steps", "5000001 steps is outside 1..=5000000"],
    );
}

#[test]
fn a_failed_run_adds_no_file_and_names_the_one_it_could_not_write() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::write(d.join("r.csv"), "state,action,reward\n0,0,1\n").unwrap();
    // values.csv is blocked by a folder of that name.
    std::fs::create_dir_all(d.join("s/values.csv")).unwrap();
    fails(
        d,
        &["solve", "--highway", "--reward", "r.csv", "--out", "s"],
        1,
        &["cannot write s/values.csv"],
    );
    assert_eq!(files_in(&d.join("s")), ["values.csv"]);
    // report.json is blocked: neither policy.csv nor reward.csv appears.
    std::fs::create_dir_all(d.join("t/report.json")).unwrap();
    fails(
        d,
        &["train", "--style", "LM3", "--out", "t"],
        1,
        &["cannot write t/report.json"],
    );
    assert_eq!(files_in(&d.join("t")), ["report.json"]);
    // Nothing is left beside them either.
    assert_eq!(files_in(d), ["r.csv", "s", "t"]);
}

#[test]
fn messages_escape_control_characters_and_say_each_io_error_once() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::write(d.join("e.csv"), "state,action,reward\n0,0,\x1b[2J\n").unwrap();
    let line = fails(
        d,
        &["solve", "--highway", "--reward", "e.csv", "--out", "s"],
        1,
        &["e.csv:2: field `reward`: expected a number, found `\\x1b[2J`"],
    );
    assert!(!line.contains('\x1b'), "{line:?}");
    std::fs::create_dir(d.join("dir.csv")).unwrap();
    let line = fails(
        d,
        &["drive", "--style", "LM3", "--csv", "dir.csv"],
        1,
        &["dir.csv"],
    );
    assert_eq!(line.matches("os error").count(), 1, "{line}");
    // An export that cannot be written says so, without the hint about --style.
    assert!(run_in(d, &["keygen", "--out", "k"]).status.success());
    std::fs::create_dir(d.join("img.hwi")).unwrap();
    assert!(
        run_in(d, &["train", "--style", "LM3", "--out", "t"])
            .status
            .success()
    );
    let line = fails(
        d,
        &[
            "export",
            "--policy",
            "t/policy.csv",
            "--key",
            "k/hwirl.key",
            "--seq",
            "1",
            "--out",
            "img.hwi",
        ],
        1,
        &["img.hwi", "cannot write"],
    );
    assert!(!line.contains("style"), "{line}");
    assert_eq!(line.matches("os error").count(), 1, "{line}");
    // ... and with it where the style name is what was refused.
    fails(
        d,
        &[
            "export",
            "--policy",
            "t/policy.csv",
            "--key",
            "k/hwirl.key",
            "--seq",
            "1",
            "--out",
            "img2.hwi",
            "--style",
            "way too long a style name",
        ],
        1,
        &["style name `way too long a style name`"],
    );
}

#[test]
fn gif_and_svg_outputs_respect_the_umask() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let bin = env!("CARGO_BIN_EXE_hwirl");
    for umask in ["022", "027"] {
        for ext in ["gif", "svg", "csv"] {
            let out = format!("{umask}.{ext}");
            let cmd = if ext == "csv" {
                format!("umask {umask} && '{bin}' drive --style LM3 --csv {out}")
            } else {
                format!("umask {umask} && '{bin}' render --style LM3 --out {out}")
            };
            let status = Command::new("sh")
                .current_dir(d)
                .args(["-c", &cmd])
                .output()
                .unwrap()
                .status;
            assert!(status.success(), "{cmd}");
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(d.join(&out))
                .unwrap()
                .permissions()
                .mode()
                & 0o777;
            let mask = u32::from_str_radix(umask, 8).unwrap();
            assert_eq!(mode, 0o666 & !mask, "{out}: mode {mode:o}");
        }
    }
}
