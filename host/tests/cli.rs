//! The `hwirl` binary as a user runs it: exit codes, output shapes, error messages.

use std::process::Command;

fn hwirl(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hwirl"))
        .args(args)
        .output()
        .expect("run hwirl");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn styles_lists_all_nineteen() {
    let (ok, out, _) = hwirl(&["styles"]);
    assert!(ok);
    assert_eq!(out.lines().count(), 19);
    assert!(out.lines().any(|l| l.starts_with("LM3 ")));
}

#[test]
fn drive_json_has_the_documented_fields_and_csv_has_every_step() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("lm3.csv");
    let (ok, out, err) = hwirl(&[
        "drive",
        "--style",
        "lm3",
        "--steps",
        "1200",
        "--seed",
        "7",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["steps"], 1200);
    assert_eq!(v["collisions"], 0);
    let lanes = v["lane_fraction"].as_array().unwrap();
    assert_eq!(lanes.len(), 5);
    let total: f64 = lanes.iter().map(|x| x.as_f64().unwrap()).sum();
    assert!((total - 1.0).abs() < 1e-9);
    let off = v["off_road_fraction"].as_f64().unwrap();
    assert!((off - lanes[0].as_f64().unwrap() - lanes[4].as_f64().unwrap()).abs() < 1e-12);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().next(), Some("t,lane,d1,d2,d3,action"));
    assert_eq!(text.lines().count(), 1201);
}

#[test]
fn unknown_style_fails_with_the_valid_names() {
    let (ok, _, err) = hwirl(&["drive", "--style", "XYZ"]);
    assert!(!ok);
    assert!(
        err.contains("unknown driving style") && err.contains("LM3"),
        "{err}"
    );
}

#[test]
fn missing_policy_file_fails_with_its_name() {
    let (ok, _, err) = hwirl(&["drive", "--policy", "/nonexistent/p.csv"]);
    assert!(!ok);
    assert!(err.contains("/nonexistent/p.csv: cannot read"), "{err}");
}

#[test]
fn every_subcommand_help_shows_an_example() {
    for cmd in ["styles", "drive", "play", "watch", "render"] {
        let (ok, out, err) = hwirl(&[cmd, "--help"]);
        assert!(ok, "{cmd}: {err}");
        let examples = out.split_once("Example").map(|(_, rest)| rest);
        assert!(
            examples.is_some_and(|e| e.contains(&format!("hwirl {cmd}"))),
            "{cmd} --help has no example:\n{out}"
        );
    }
}

#[test]
fn play_and_watch_refuse_a_pipe_with_one_line_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("me.csv");
    let (ok, out, err) = hwirl(&["play", "--record", rec.to_str().unwrap()]);
    assert!(!ok);
    assert!(out.is_empty());
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: stdout is not a terminal"), "{err}");
    assert!(!rec.exists());
    let (ok, _, err) = hwirl(&["watch", "--vs", "--style", "LM3", "--style", "LN"]);
    assert!(!ok);
    assert!(
        err.contains("`hwirl watch` needs an interactive terminal"),
        "{err}"
    );
}

#[test]
fn render_writes_an_svg_with_one_ego_point_per_step() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("lm3.svg");
    let (ok, out, err) = hwirl(&[
        "render",
        "--style",
        "LM3",
        "--seed",
        "7",
        "--steps",
        "250",
        "--out",
        svg.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(
        out.starts_with("wrote ") && out.contains("(LM3, 250 steps)"),
        "{out}"
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"));
    // One row (250 < 300 steps): the ego path is the one polyline with 250 points.
    let longest = text
        .split("points=\"")
        .skip(1)
        .map(|p| p.split('"').next().unwrap().split_whitespace().count())
        .max();
    assert_eq!(longest, Some(250));
}

#[test]
fn render_compares_a_recording_with_a_style_on_its_traffic() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("me.csv");
    let (ok, _, err) = hwirl(&[
        "drive",
        "--style",
        "MN",
        "--steps",
        "120",
        "--seed",
        "4",
        "--csv",
        rec.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let gif = dir.path().join("vs.gif");
    let (ok, out, err) = hwirl(&[
        "render",
        "--vs",
        "--demo",
        rec.to_str().unwrap(),
        "--style",
        "MN",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("(me.csv vs MN, 119 steps)"), "{out}");
    assert!(std::fs::read(&gif).unwrap().starts_with(b"GIF89a"));
}

#[test]
fn render_errors_are_one_line_naming_what_and_where() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "t,lane,d1,d2,d3,action\n0,2,9,9,12,2\n").unwrap();
    let out = dir.path().join("x.svg");
    let cases: [(&[&str], String); 4] = [
        (
            &["--demo", bad.to_str().unwrap()],
            format!("{}:2: field `d3`", bad.display()),
        ),
        (
            &["--policy", "/nonexistent/p.csv"],
            "/nonexistent/p.csv: cannot read".to_owned(),
        ),
        (
            &["--style", "LM3", "--policy", "/nonexistent/p.csv"],
            "give exactly one driver (or two with --vs)".to_owned(),
        ),
        (
            &["--vs", "--style", "LM3"],
            "--vs needs exactly two drivers".to_owned(),
        ),
    ];
    for (args, expected) in cases {
        let mut all = vec!["render"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["--out", out.to_str().unwrap()]);
        let (ok, _, err) = hwirl(&all);
        assert!(!ok, "{all:?}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(&expected), "{all:?}: {err}");
    }
    let png = dir.path().join("x.png");
    let (ok, _, err) = hwirl(&["render", "--style", "LN", "--out", png.to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains("x.png: unknown picture format"), "{err}");
    assert!(!out.exists() && !png.exists());
}

#[test]
fn compare_and_bench_irl_refuse_zero_seeds_with_one_line() {
    for cmd in ["compare", "bench-irl"] {
        let (ok, out, err) = hwirl(&[cmd, "--seeds", "0"]);
        assert!(!ok, "{cmd}");
        assert!(out.is_empty(), "{cmd}: {out}");
        assert!(err.contains("--seeds"), "{cmd}: {err}");
    }
}
