//! Every class of bad input, through the `hwirl` binary as a user meets it: a non-zero
//! exit status and one line on stderr naming what was wrong and where.

use std::path::Path;

mod common;

use common::hwirl_in as hwirl;

/// Assert the command fails with one stderr line containing every fragment.
fn fails_with(dir: &Path, args: &[&str], fragments: &[&str]) {
    let (ok, _, err) = hwirl(dir, args);
    assert!(!ok, "hwirl {args:?} succeeded");
    let err = err.trim_end();
    assert_eq!(
        err.lines().count(),
        1,
        "hwirl {args:?}: not one line:\n{err}"
    );
    for f in fragments {
        assert!(err.contains(f), "hwirl {args:?}: `{err}` lacks `{f}`");
    }
}

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).unwrap();
}

/// A tiny valid MDP folder with one bad file swapped in.
fn mdp_folder(dir: &Path, name: &str, transitions: &str) {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    write(&d, "transitions.csv", transitions);
    write(&d, "start.csv", "state,probability\n0,1\n");
    write(&d, "features.csv", "state,f0\n0,1\n1,0\n");
}

#[test]
fn bad_files_and_arguments_are_one_line_errors_naming_the_problem() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    // Missing and empty files.
    fails_with(
        d,
        &["drive", "--policy", "missing.csv"],
        &["missing.csv: cannot read"],
    );
    write(d, "empty.csv", "");
    fails_with(
        d,
        &["drive", "--policy", "empty.csv"],
        &["empty.csv: empty file"],
    );
    // Wrong header, ragged row, non-number, NaN, infinity, out-of-range values.
    write(d, "header.csv", "a,b\n0,1\n");
    fails_with(
        d,
        &["train", "--demo", "header.csv", "--out", "o"],
        &["header.csv:1: wrong header", "t,lane,d1,d2,d3,action"],
    );
    write(d, "lane.csv", "t,lane,d1,d2,d3,action\n0,9,9,9,9,2\n");
    fails_with(
        d,
        &["train", "--demo", "lane.csv", "--out", "o"],
        &["lane.csv:2: field `lane`: 9 is out of range (expected 0..5)"],
    );
    write(d, "action.csv", "state,action\n0,7\n");
    fails_with(
        d,
        &["drive", "--policy", "action.csv"],
        &["action.csv:2: field `action`: 7 is out of range"],
    );
    write(d, "state.csv", "state,action\n5000,1\n");
    fails_with(
        d,
        &["drive", "--policy", "state.csv"],
        &["state.csv:2: field `state`: 5000 is out of range"],
    );
    for (name, text, want) in [
        (
            "ragged.csv",
            "state,action,reward\n0,0\n",
            "ragged.csv:2: expected 3 fields",
        ),
        (
            "word.csv",
            "state,action,reward\n0,0,high\n",
            "word.csv:2: field `reward`: expected a number, found `high`",
        ),
        (
            "nan.csv",
            "state,action,reward\n0,0,NaN\n",
            "nan.csv:2: field `reward`: expected a finite number, found `NaN`",
        ),
        (
            "inf.csv",
            "state,action,reward\n0,0,-inf\n",
            "inf.csv:2: field `reward`: expected a finite number, found `-inf`",
        ),
    ] {
        write(d, name, text);
        fails_with(
            d,
            &["solve", "--highway", "--reward", name, "--out", "o"],
            &[want],
        );
    }
    // Probabilities that do not sum to 1, and an action without transitions.
    mdp_folder(
        d,
        "sum",
        "state,action,next_state,probability\n0,0,1,0.7\n1,0,0,1\n",
    );
    write(d, "r.csv", "state,action,reward\n0,0,1\n");
    fails_with(
        d,
        &["solve", "--mdp", "sum", "--reward", "r.csv", "--out", "o"],
        &["transitions.csv:2: probabilities of state 0 action 0 sum to 0.7, not 1"],
    );
    mdp_folder(
        d,
        "gap",
        "state,action,next_state,probability\n0,0,1,1\n1,1,0,1\n",
    );
    fails_with(
        d,
        &["solve", "--mdp", "gap", "--reward", "r.csv", "--out", "o"],
        &["transitions.csv: state 0 has no transitions for action 1"],
    );
    // A style that does not exist names the valid ones; a bad flag value says why.
    fails_with(
        d,
        &["train", "--style", "XYZ", "--out", "o"],
        &["unknown driving style", "LN, MN", "ROB"],
    );
    fails_with(
        d,
        &["drive", "--style", "LN", "--noise", "2"],
        &["--noise", "expected a number in [0, 1]"],
    );
    fails_with(
        d,
        &[
            "solve",
            "--highway",
            "--reward",
            "r.csv",
            "--gamma",
            "1.5",
            "--out",
            "o",
        ],
        &["--gamma must be in [0, 1)"],
    );
    // Nothing was half-written by any of the failures above.
    assert!(!d.join("o").exists(), "a failed command left output behind");
}

#[test]
fn images_with_a_wrong_key_or_damage_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    assert!(hwirl(d, &["keygen", "--out", "a"]).0);
    assert!(hwirl(d, &["keygen", "--out", "b"]).0);
    assert!(
        hwirl(
            d,
            &[
                "export",
                "--rules",
                "LN",
                "--key",
                "a/hwirl.key",
                "--seq",
                "1",
                "--out",
                "ln.hwi"
            ]
        )
        .0
    );
    fails_with(
        d,
        &["inspect", "ln.hwi", "--pubkey", "b/hwirl.pub"],
        &["ln.hwi: image check failed", "signed for another key"],
    );
    let mut bytes = std::fs::read(d.join("ln.hwi")).unwrap();
    bytes[500] ^= 0x10;
    std::fs::write(d.join("flipped.hwi"), &bytes).unwrap();
    fails_with(
        d,
        &["inspect", "flipped.hwi", "--pubkey", "a/hwirl.pub"],
        &["flipped.hwi: image check failed", "SHA-256 mismatch"],
    );
    std::fs::write(d.join("short.hwi"), &bytes[..40]).unwrap();
    fails_with(
        d,
        &["inspect", "short.hwi"],
        &["short.hwi: image check failed"],
    );
    // A secret key file that is not one.
    fails_with(
        d,
        &[
            "export",
            "--rules",
            "LN",
            "--key",
            "a/hwirl.pub",
            "--seq",
            "1",
            "--out",
            "x.hwi",
        ],
        &["a/hwirl.pub"],
    );
    assert!(!d.join("x.hwi").exists());
}
