//! The `hwirl` binary as a user runs it: exit codes, output shapes, error messages.

mod common;

use common::hwirl;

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

/// keygen -> export -> inspect, as the README shows it.
#[test]
fn keygen_export_inspect_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    let (ok, out, err) = hwirl(&["keygen", "--out", &d("keys")]);
    assert!(ok, "{err}");
    let public = std::fs::read_to_string(d("keys/hwirl.pub")).unwrap();
    assert!(
        public.starts_with("-----BEGIN PUBLIC KEY-----\n"),
        "{public}"
    );
    let public = hwirl::image::public_key_hex(&hwirl::image::parse_public_key(&public).unwrap());
    assert!(out.contains(&format!("public key: {public}")), "{out}");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(d("keys/hwirl.key"))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600);
    }
    // A second keygen refuses to overwrite the secret key.
    let before = std::fs::read(d("keys/hwirl.key")).unwrap();
    let (ok, _, err) = hwirl(&["keygen", "--out", &d("keys")]);
    assert!(!ok);
    assert!(err.contains("refusing to overwrite"), "{err}");
    assert_eq!(std::fs::read(d("keys/hwirl.key")).unwrap(), before);

    let mut csv = String::from("state,action\n");
    for s in hwirl::core::highway::State::all() {
        use hwirl::core::style::Policy;
        let a = hwirl::core::style::Style::LM3.action(s);
        csv.push_str(&format!("{},{}\n", s.index(), a.index()));
    }
    std::fs::write(d("lm3.csv"), csv).unwrap();
    let (ok, out, err) = hwirl(&[
        "export",
        "--policy",
        &d("lm3.csv"),
        "--key",
        &d("keys/hwirl.key"),
        "--seq",
        "3",
        "--out",
        &d("lm3.hwi"),
    ]);
    assert!(ok, "{err}");
    assert!(
        out.contains("1788 bytes, style lm3, sequence 3, version 0.0.0+0"),
        "{out}"
    );

    let (ok, out, err) = hwirl(&["inspect", &d("lm3.hwi"), "--pubkey", &d("keys/hwirl.pub")]);
    assert!(ok, "{err}");
    assert!(out.contains("check:       valid"), "{out}");
    assert!(out.contains("signature:   checked"), "{out}");
    let (ok, out, _) = hwirl(&["inspect", &d("lm3.hwi"), "--json"]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["valid"], true);
    assert_eq!(v["signature_checked"], false);
    assert_eq!(v["header"]["sequence"], 3);
    let lanes = v["summary"]["lane_histogram"].as_array().unwrap();
    assert_eq!(lanes.iter().map(|x| x.as_u64().unwrap()).sum::<u64>(), 5000);

    // Another key: the signature check fails, the exit status says so.
    let (ok, _, _) = hwirl(&["keygen", "--out", &d("other")]);
    assert!(ok);
    let (ok, out, err) = hwirl(&["inspect", &d("lm3.hwi"), "--pubkey", &d("other/hwirl.pub")]);
    assert!(!ok);
    assert!(
        out.contains("check:       FAILED: image is signed for another key"),
        "{out}"
    );
    assert!(
        err.contains("lm3.hwi: image check failed: image is signed for another key"),
        "{err}"
    );
    // A damaged image: the SHA-256 fails, even without a key.
    let mut bytes = std::fs::read(d("lm3.hwi")).unwrap();
    bytes[500] ^= 0x20;
    std::fs::write(d("bad.hwi"), bytes).unwrap();
    let (ok, out, _) = hwirl(&["inspect", &d("bad.hwi"), "--json"]);
    assert!(!ok);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["error_kind"], "Hash");
}

#[test]
fn export_errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    let (ok, _, err) = hwirl(&["keygen", "--out", &d("k")]);
    assert!(ok, "{err}");
    std::fs::write(d("a-policy-file-with-a-long-name.csv"), "state,action\n").unwrap();
    let (ok, _, err) = hwirl(&[
        "export",
        "--policy",
        &d("a-policy-file-with-a-long-name.csv"),
        "--key",
        &d("k/hwirl.key"),
        "--seq",
        "1",
        "--out",
        &d("x.hwi"),
    ]);
    assert!(!ok);
    assert!(err.contains("5000 of 5000 states have no action"), "{err}");
    let mut csv = String::from("state,action\n");
    for s in 0..5000 {
        csv.push_str(&format!("{s},2\n"));
    }
    std::fs::write(d("a-policy-file-with-a-long-name.csv"), csv).unwrap();
    let (ok, _, err) = hwirl(&[
        "export",
        "--policy",
        &d("a-policy-file-with-a-long-name.csv"),
        "--key",
        &d("k/hwirl.key"),
        "--seq",
        "1",
        "--out",
        &d("x.hwi"),
    ]);
    assert!(!ok);
    assert!(
        err.contains("give --style NAME") && err.contains("1..=16 printable ASCII"),
        "{err}"
    );
    assert!(!dir.path().join("x.hwi").exists());
    let (ok, _, err) = hwirl(&[
        "export",
        "--policy",
        &d("a-policy-file-with-a-long-name.csv"),
        "--key",
        &d("k/hwirl.pub"),
        "--seq",
        "1",
        "--style",
        "MA",
        "--out",
        &d("x.hwi"),
    ]);
    // A public key is not a secret key.
    assert!(!ok);
    assert!(
        err.contains("hwirl.pub: this is a public key; give the secret key"),
        "{err}"
    );
    // A style's rule policy needs no file; the image holds exactly that policy.
    let (ok, out, err) = hwirl(&[
        "export",
        "--rules",
        "rm3",
        "--key",
        &d("k/hwirl.key"),
        "--seq",
        "4",
        "--out",
        &d("rm3.hwi"),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("style RM3, sequence 4"), "{out}");
    let bytes = std::fs::read(d("rm3.hwi")).unwrap();
    let key = hwirl::image::read_public_key(std::path::Path::new(&d("k/hwirl.pub"))).unwrap();
    let image = hwirl::core::image::ValidImage::validate(&bytes, &key).unwrap();
    {
        use hwirl::core::style::Policy;
        let rm3 = hwirl::core::style::Style::RM3;
        assert!(hwirl::core::highway::State::all().all(|s| image.action(s) == rm3.action(s)));
    }
    let (ok, _, err) = hwirl(&[
        "export",
        "--key",
        &d("k/hwirl.key"),
        "--seq",
        "1",
        "--out",
        &d("y.hwi"),
    ]);
    assert!(!ok);
    assert!(err.contains("--policy") && err.contains("--rules"), "{err}");
    let (ok, _, err) = hwirl(&["inspect", &d("missing.hwi")]);
    assert!(!ok);
    assert!(err.contains("missing.hwi: cannot read"), "{err}");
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

#[test]
fn export_trains_with_the_settings_it_is_given() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    let (ok, _, err) = hwirl(&["keygen", "--out", &d("k")]);
    assert!(ok, "{err}");
    let export = |extra: &[&str], out: &str| {
        let mut args = vec![
            "export",
            "--train-style",
            "LM3",
            "--with-projection",
            "--set",
            "learn.irl.max_iterations=3",
            "--key",
        ];
        let key = d("k/hwirl.key");
        let out = d(out);
        args.extend([key.as_str(), "--seq", "1", "--out", out.as_str()]);
        args.extend(extra);
        let (ok, _, err) = hwirl(&args);
        assert!(ok, "{err}");
        let (ok, json, err) = hwirl(&["inspect", &out, "--json"]);
        assert!(ok, "{err}");
        serde_json::from_str::<serde_json::Value>(json.trim()).unwrap()
    };
    let gamma = |v: &serde_json::Value| v["summary"]["projection"]["gamma"].as_f64().unwrap();
    let default = export(&[], "default.hwi");
    let set = export(&["--set", "gamma=0.99"], "set.hwi");
    let flag = export(&["--gamma", "0.99"], "flag.hwi");
    assert!((gamma(&default) - 0.999).abs() < 1e-6, "{default}");
    assert!((gamma(&set) - 0.99).abs() < 1e-6, "{set}");
    // The fingerprint is the hash of the settings trained with.
    assert_ne!(
        default["payload"]["fingerprint"],
        set["payload"]["fingerprint"]
    );
    assert_eq!(
        set["payload"]["fingerprint"],
        flag["payload"]["fingerprint"]
    );

    // Settings only mean something to a training export.
    let (ok, _, err) = hwirl(&[
        "export",
        "--rules",
        "LM3",
        "--set",
        "gamma=0.99",
        "--key",
        &d("k/hwirl.key"),
        "--seq",
        "1",
        "--out",
        &d("rules.hwi"),
    ]);
    assert!(!ok);
    assert!(
        err.contains("--set sets how a policy is trained: it needs --train-style"),
        "{err}"
    );
    assert!(!dir.path().join("rules.hwi").exists());
}
