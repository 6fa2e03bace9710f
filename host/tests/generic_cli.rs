//! The generic-format and scoring commands through the `hwirl` binary: the paper's method
//! on an MDP folder (`irl --features pca`), `export-mdp --demo-style`, `train` from several
//! drives, `score`, `solve`'s tolerances, and `bench-scale`'s per-run lines.

use std::path::Path;

use hwirl::core::style::Style;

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

/// Run hwirl in `dir` (the arguments split at spaces) and insist that it fails with one
/// line on stderr containing `fragment`.
fn fails(dir: &Path, args: &str, fragment: &str) {
    let args: Vec<&str> = args.split_whitespace().collect();
    let (success, out, err) = hwirl(dir, &args);
    assert!(!success, "hwirl {args:?} succeeded: {out}");
    assert_eq!(err.trim_end().lines().count(), 1, "hwirl {args:?}: {err}");
    assert!(
        err.contains(fragment),
        "hwirl {args:?}: `{err}` lacks `{fragment}`"
    );
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap()
}

fn json(dir: &Path, name: &str) -> serde_json::Value {
    serde_json::from_str(&read(dir, name)).unwrap()
}

/// `irl --features pca --importance` on the exported highway, with the 17 training styles'
/// episodes as the basis and the initial-policy seed `train` uses for LM3, learns exactly
/// the policy `train --style LM3` learns (the same PCA, the same importance-rated
/// features), so `score` gives both the same similarity. Only the learned reward differs,
/// in its 13th digit or so: the learners' feature expectations are exact occupancies on
/// the folder's sparse transitions there and on the factored highway here, the same sums
/// in another order.
#[test]
fn irl_pca_on_the_exported_highway_learns_what_train_learns() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let all = ok(d, "export-mdp --out hw --demo-style all");
    assert!(all.contains("19 episodes"), "{all}");
    let episodes = read(&d.join("hw"), "episodes.csv");
    let names: Vec<&str> = episodes.lines().skip(1).collect();
    assert_eq!(names.len(), 19);
    assert_eq!(names[10], "10,LM3");
    let training: Vec<&str> = Style::ALL
        .iter()
        .filter(|s| !s.is_test_style())
        .map(|s| s.name())
        .collect();
    ok(
        d,
        &format!("export-mdp --out basis --demo-style {}", training.join(",")),
    );
    ok(d, "export-mdp --out lm3 --demo-style lm3");
    // One episode per style: the LM3 episode of `all` is the file of `lm3` alone.
    let lm3_rows: Vec<String> = read(&d.join("hw"), "demonstrations.csv")
        .lines()
        .filter(|l| l.starts_with("10,"))
        .map(|l| l.replacen("10,", "0,", 1))
        .collect();
    let alone: Vec<String> = read(&d.join("lm3"), "demonstrations.csv")
        .lines()
        .skip(1)
        .map(str::to_owned)
        .collect();
    assert_eq!(lm3_rows, alone);

    let lm3 = Style::ALL.iter().position(|&s| s == Style::LM3).unwrap();
    let seed = hwirl::seeds::initial_policy(1, lm3).to_string();
    let line = ok(
        d,
        &format!(
            "irl --mdp hw --demos lm3/demonstrations.csv --features pca --importance \
             --basis basis/demonstrations.csv --seed {seed} --out irl"
        ),
    );
    assert!(
        line.contains(
            "d = 16 abstract features (PCA of 17 basis episodes, with importance rating)"
        ),
        "{line}"
    );
    let train_line = ok(d, "train --style LM3 --out train");
    assert_eq!(
        read(&d.join("irl"), "policy.csv"),
        read(&d.join("train"), "policy.csv")
    );
    let (irl, train) = (
        json(&d.join("irl"), "report.json"),
        json(&d.join("train"), "report.json"),
    );
    assert_eq!(irl["features"]["k"], train["d"]);
    assert_eq!(irl["best_iteration"], train["best_iteration"]);
    assert_eq!(irl["converged"], train["converged"]);
    if irl["converged"] == false {
        // Stopping at the cap is said in the printed line, not only in report.json, and
        // in the same words by both commands (issue 23 §5).
        let note = " (NOT CONVERGED: stopped at its iteration cap)";
        assert!(line.contains(note), "{line}");
        assert!(train_line.contains(note), "{train_line}");
    }
    let w = |v: &serde_json::Value| -> Vec<f64> {
        v["w"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let (wi, wt) = (w(&irl), w(&train));
    let scale = wt.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (a, b) in wi.iter().zip(&wt) {
        assert!((a - b).abs() <= 1e-9 * scale, "w differs: {a} vs {b}");
    }
    let score = |policy: &str| -> serde_json::Value {
        serde_json::from_str(&ok(
            d,
            &format!("score --policy {policy} --style LM3 --json"),
        ))
        .unwrap()
    };
    let (a, b) = (score("irl/policy.csv"), score("train/policy.csv"));
    assert_eq!(a["similarity_all"], b["similarity_all"]);
    assert_eq!(a["similarity_visited"], b["similarity_visited"]);
    assert_eq!(a["similarity_all"], train["similarity"]["similarity_all"]);

    // The PCA needs two episodes; importance needs the PCA.
    let irl = "irl --mdp hw --demos lm3/demonstrations.csv --out x";
    fails(
        d,
        &format!("{irl} --features pca"),
        "at least two different episodes",
    );
    fails(
        d,
        &format!("{irl} --importance"),
        "--importance needs --features pca",
    );
    fails(
        d,
        "export-mdp --out x --demo-style LM3,lm3",
        "names LM3 twice",
    );
    assert!(!d.join("x").exists());
}

/// `score` against a style and against another policy, over all states and weighted by
/// the reference's visits or a demonstration's, as one line or JSON.
#[test]
fn score_compares_a_policy_with_a_style_or_another_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    ok(d, "export-mdp --out hw --demo-style MN");
    std::fs::write(d.join("zero.csv"), "state,action,reward\n0,0,0\n").unwrap();
    ok(d, "solve --highway --reward zero.csv --out zero");
    ok(d, "drive --style MN --csv mn.csv");
    // The zero reward's greedy policy keeps action 0 everywhere: "steer to lane 0".
    let line = ok(d, "score --policy zero/policy.csv --style LOA");
    assert!(
        line.starts_with("zero/policy.csv vs LOA: same action in "),
        "{line}"
    );
    let v: serde_json::Value = serde_json::from_str(&ok(
        d,
        "score --policy zero/policy.csv --reference zero/policy.csv --json",
    ))
    .unwrap();
    assert_eq!(v["similarity_all"], 1.0);
    assert_eq!(v["similarity_visited"], 1.0);
    assert_eq!(v["agreeing_states"], 5000);
    for visits in ["mn.csv", "hw/demonstrations.csv"] {
        let args = format!("score --policy zero/policy.csv --style MN --visits {visits} --json");
        let v: serde_json::Value = serde_json::from_str(&ok(d, &args)).unwrap();
        // MN keeps to the road: it almost never steers to lane 0 where it drives.
        let visited = v["similarity_visited"].as_f64().unwrap();
        assert!((0.0..0.01).contains(&visited), "{visits}: {v}");
        assert_eq!(v["weights"], visits);
    }
    fails(d, "score --policy zero/policy.csv", "--style");
    fails(d, "score --policy nope.csv --style MN", "nope.csv");
}

/// `train --demo A --demo B`: the zetas are averaged, so a drive given twice learns what
/// it learns alone, and the report counts the demonstrations.
#[test]
fn train_learns_from_several_demonstrations() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    ok(d, "drive --style RA --seed 3 --csv a.csv");
    ok(d, "drive --style RA --seed 4 --csv b.csv");
    ok(d, "train --demo a.csv --out one");
    ok(d, "train --demo a.csv --demo a.csv --out twice");
    let line = ok(d, "train --demo a.csv --demo b.csv --style RA --out two");
    assert!(line.starts_with("trained on a.csv + b.csv"), "{line}");
    assert!(line.contains("similarity to RA"), "{line}");
    assert_eq!(
        read(&d.join("one"), "policy.csv"),
        read(&d.join("twice"), "policy.csv")
    );
    assert_eq!(json(&d.join("two"), "report.json")["demonstrations"], 2);
    assert_eq!(json(&d.join("one"), "report.json")["demonstrations"], 1);
}

/// `solve --tolerance` is relative to the reward's value scale: a reward and the same
/// reward times 1e-9 take the same sweeps; `--absolute-tolerance` is in reward units.
/// NaN, negative and infinite tolerances are refused with one line, before any output.
#[test]
fn solve_tolerance_is_relative_and_bad_ones_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::create_dir(d.join("m")).unwrap();
    std::fs::write(
        d.join("m/transitions.csv"),
        "state,action,next_state,probability\n0,0,0,0.5\n0,0,1,0.5\n0,1,2,0.9\n0,1,0,0.1\n\
         1,0,1,0.7\n1,0,2,0.3\n1,1,0,0.6\n1,1,2,0.4\n2,0,2,0.2\n2,0,0,0.8\n2,1,1,1\n",
    )
    .unwrap();
    std::fs::write(d.join("m/start.csv"), "state,probability\n0,1\n").unwrap();
    std::fs::write(
        d.join("big.csv"),
        "state,action,reward\n0,0,0.3\n1,1,1\n2,0,-0.5\n",
    )
    .unwrap();
    std::fs::write(
        d.join("tiny.csv"),
        "state,action,reward\n0,0,0.3e-9\n1,1,1e-9\n2,0,-0.5e-9\n",
    )
    .unwrap();
    let sweeps = |reward: &str, extra: &str| -> u64 {
        ok(
            d,
            &format!("solve --mdp m --reward {reward} --gamma 0.99 --out o {extra}"),
        );
        let report = json(&d.join("o"), "report.json");
        assert_eq!(report["converged"], true);
        report["sweeps"].as_u64().unwrap()
    };
    let (big, tiny) = (sweeps("big.csv", ""), sweeps("tiny.csv", ""));
    assert_eq!(big, tiny);
    // An absolute 1e-9 on a reward of size 1e-9 is met almost at once.
    assert!(sweeps("tiny.csv", "--absolute-tolerance 1e-9") < tiny / 2);
    for (flag, bad) in [
        ("--tolerance", "NaN"),
        ("--tolerance", "-1"),
        ("--tolerance", "inf"),
        ("--tolerance", "0"),
        ("--absolute-tolerance", "-1e-3"),
        ("--absolute-tolerance", "inf"),
    ] {
        fails(
            d,
            &format!("solve --mdp m --reward big.csv {flag} {bad} --out refused"),
            &format!("{flag} must be a positive finite number"),
        );
        assert!(!d.join("refused").exists(), "{flag} {bad} wrote output");
    }
}

/// `bench-scale` says each run on stderr as it ends (a long run shows what it measured so
/// far) and writes the same rows, with policy iteration's counts, into scale.csv and
/// scale.json.
#[test]
fn bench_scale_reports_each_run_as_it_ends() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let (success, out, err) = hwirl(
        d,
        &[
            "bench-scale",
            "--max-states",
            "1024",
            "--gamma",
            "0.99",
            "--out",
            "s",
        ],
    );
    assert!(success, "{err}");
    assert!(out.contains("wrote"), "{out}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 3, "a header and one line per run: {err}");
    assert!(lines[0].contains("states") && lines[0].contains("sweeps"));
    for (line, method) in lines[1..].iter().zip(["vi", "pi"]) {
        let fields: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(
            &fields[..5],
            ["1024", "4", "16368", method, "0.99"],
            "{line}"
        );
    }
    let csv = read(&d.join("s"), "scale.csv");
    assert_eq!(csv.lines().count(), 3, "{csv}");
    let report = json(&d.join("s"), "scale.json");
    let rows = report["rows"].as_array().unwrap();
    assert!(rows[0]["pi"].is_null(), "value iteration has no PI counts");
    assert!(
        rows[1]["pi"]["evaluations"].as_u64().unwrap() >= 1,
        "{}",
        rows[1]
    );
}

/// Regression: an MDP folder with more than 256 actions was read, and `solve` wrote a
/// policy of wrapped `u8` actions (action 256 became 0). It is refused, naming the limit;
/// 256 actions are solved.
#[test]
fn an_mdp_folder_of_more_than_256_actions_is_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    for actions in [256, 257] {
        let m = d.join(format!("m{actions}"));
        std::fs::create_dir(&m).unwrap();
        let mut t = String::from("state,action,next_state,probability\n");
        for a in 0..actions {
            t.push_str(&format!("0,{a},0,1\n"));
        }
        std::fs::write(m.join("transitions.csv"), t).unwrap();
        std::fs::write(m.join("start.csv"), "state,probability\n0,1\n").unwrap();
    }
    // The best action is the last one.
    std::fs::write(d.join("r256.csv"), "state,action,reward\n0,255,1\n").unwrap();
    std::fs::write(d.join("r257.csv"), "state,action,reward\n0,256,1\n").unwrap();
    ok(
        d,
        "solve --mdp m256 --reward r256.csv --gamma 0.9 --out o256",
    );
    assert_eq!(read(&d.join("o256"), "policy.csv"), "state,action\n0,255\n");
    fails(
        d,
        "solve --mdp m257 --reward r257.csv --gamma 0.9 --out o257",
        "field `action`: action 256 makes 257 actions, more than the limit of 256",
    );
    assert!(!d.join("o257").exists());
}

/// Regression: the best responses' caps (a million sweeps, a million occupancy steps)
/// were hard-coded and a run that hit them printed like any other. Two states that swap
/// every step never settle at gamma 1 - 1e-7: `irl` says so and writes the count.
#[test]
fn irl_reports_best_responses_stopped_at_their_caps() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::create_dir(d.join("m")).unwrap();
    std::fs::write(
        d.join("m/transitions.csv"),
        "state,action,next_state,probability\n0,0,1,1\n1,0,0,1\n",
    )
    .unwrap();
    std::fs::write(d.join("m/start.csv"), "state,probability\n0,1\n").unwrap();
    std::fs::write(d.join("m/features.csv"), "state,f0\n0,1\n1,0\n").unwrap();
    std::fs::write(
        d.join("demos.csv"),
        "episode,t,state,action\n0,0,0,0\n0,1,1,0\n0,2,0,0\n",
    )
    .unwrap();
    let out = ok(
        d,
        "irl --mdp m --demos demos.csv --gamma 0.9999999 --set learn.irl.max_iterations=1 --out o",
    );
    assert!(
        out.contains(
            "CAPPED: a best response stopped at 1000000 sweeps or an occupancy at 1000000 steps"
        ),
        "{out}"
    );
    assert!(
        json(&d.join("o"), "report.json")["capped"]
            .as_u64()
            .unwrap()
            >= 1
    );
    let out = ok(d, "irl --mdp m --demos demos.csv --gamma 0.9 --out o9");
    assert!(!out.contains("CAPPED"), "{out}");
    assert!(json(&d.join("o9"), "report.json").get("capped").is_none());
}
