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
