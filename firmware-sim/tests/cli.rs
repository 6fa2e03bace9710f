//! The `hwirl-fw` command line: one-line errors, help with examples, the fallback report.

use std::process::Command;

fn fw(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hwirl-fw"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

#[test]
fn every_subcommand_shows_an_example() {
    for sub in ["serve", "drive"] {
        let (ok, out, _) = fw(&[sub, "--help"]);
        assert!(ok);
        assert!(
            out.contains(&format!("Examples:\n  hwirl-fw {sub} --flash")),
            "{out}"
        );
    }
}

#[test]
fn errors_are_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let flash = dir.path().join("flash.bin");
    let flash = flash.to_str().unwrap();
    let (ok, _, err) = fw(&["serve", "--flash", flash, "--listen", "10.1.2.3:7878"]);
    assert!(!ok);
    assert_eq!(
        err,
        "error: 10.1.2.3:7878: the simulator only listens on loopback addresses (127.0.0.0/8, ::1)\n"
    );
    let short = dir.path().join("short.bin");
    std::fs::write(&short, [0xff; 100]).unwrap();
    let (ok, _, err) = fw(&["drive", "--flash", short.to_str().unwrap(), "--ticks", "10"]);
    assert!(!ok);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("100 bytes, expected a flash file of 917504 bytes"),
        "{err}"
    );
    let key = dir.path().join("bad.pub");
    std::fs::write(&key, "xyz\n").unwrap();
    let (ok, _, err) = fw(&["drive", "--flash", flash, "--pubkey", key.to_str().unwrap()]);
    assert!(!ok);
    assert!(
        err.ends_with("bad.pub: expected a public key of 64 hex digits\n"),
        "{err}"
    );
    let (ok, _, err) = fw(&["drive", "--flash", flash, "--write-size", "3"]);
    assert!(
        !ok && err.contains("expected 1, 4 or 8, found `3`"),
        "{err}"
    );
}

#[test]
fn an_empty_flash_drives_the_fallback_and_reports_it() {
    let dir = tempfile::tempdir().unwrap();
    let flash = dir.path().join("flash.bin");
    let flash = flash.to_str().unwrap();
    let (ok, out, err) = fw(&["drive", "--flash", flash, "--ticks", "2000", "--seed", "3"]);
    assert!(ok, "{err}");
    assert!(
        out.starts_with("booted: no valid image: fallback policy"),
        "{out}"
    );
    assert!(out.contains("2000 steps, 0 collisions"), "{out}");
    assert_eq!(std::fs::metadata(flash).unwrap().len(), 917_504);
    let (ok, out, _) = fw(&["drive", "--flash", flash, "--ticks", "50", "--json"]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["boot"], "fallback");
    assert_eq!(v["steps"], 50);
    assert_eq!(v["lane_fraction"].as_array().unwrap().len(), 5);
    for field in [
        "collisions",
        "off_road_fraction",
        "firmware_state_bytes",
        "lookups_per_second",
    ] {
        assert!(v[field].is_number(), "{field}");
    }
}
