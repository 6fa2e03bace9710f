//! `hwirl flash` and `hwirl drive --image` on the command line: one-line errors that name
//! the file or address, examples in the help.

use std::process::Command;

use hwirl::core::image::{EXAMPLE_SECRET_KEY, SigningKey};
use hwirl::core::style::Style;
use hwirl::image::{ExportInput, export_image};
use hwirl::policy::TabularPolicy;

fn hwirl(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hwirl"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn image(dir: &std::path::Path) -> String {
    let path = dir.join("lm3.hwi");
    let policy = TabularPolicy::from_policy(&Style::LM3);
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    export_image(&path, &ExportInput::policy_only(&policy, "LM3", 1), &key).unwrap();
    path.to_str().unwrap().to_owned()
}

#[test]
fn flash_help_has_an_example_and_errors_are_one_line() {
    let (ok, out, _) = hwirl(&["flash", "--help"]);
    assert!(
        ok && out.contains("Examples:\n  hwirl flash lm3.hwi --udp 127.0.0.1:1337"),
        "{out}"
    );
    let dir = tempfile::tempdir().unwrap();
    let img = image(dir.path());
    // Nothing answers on port 9 of loopback: a bounded number of tries.
    let (ok, _, err) = hwirl(&[
        "flash",
        &img,
        "--udp",
        "127.0.0.1:9",
        "--timeout-ms",
        "20",
        "--retries",
        "2",
    ]);
    assert!(!ok);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert_eq!(
        err,
        format!(
            "error: flashing {img}: no answer from the firmware to the MCUmgr parameters after 3 tries\n"
        )
    );
    let (ok, _, err) = hwirl(&["flash", &img, "--serial", "/nonexistent/tty"]);
    assert!(
        !ok && err.contains("cannot open serial /nonexistent/tty"),
        "{err}"
    );
    let (ok, _, err) = hwirl(&["flash", &img, "--udp", "192.0.2.1:1337"]);
    assert!(
        !ok && err.contains("only loopback addresses are allowed"),
        "{err}"
    );
    let junk = dir.path().join("junk.hwi");
    std::fs::write(&junk, b"not an image").unwrap();
    let junk = junk.to_str().unwrap();
    let (ok, _, err) = hwirl(&["flash", junk, "--udp", "127.0.0.1:9"]);
    assert!(!ok);
    assert_eq!(
        err,
        format!(
            "error: {junk}: image check failed: too short to be an image (an image has at least 1788 bytes)\n"
        )
    );
}

#[test]
fn drive_image_checks_the_signature_when_given_a_key() {
    let dir = tempfile::tempdir().unwrap();
    let img = image(dir.path());
    let (ok, out, err) = hwirl(&[
        "drive", "--image", &img, "--steps", "100", "--seed", "7", "--json",
    ]);
    assert!(ok, "{err}");
    assert_eq!(
        err,
        format!("note: {img}: signature not checked (no --pubkey)\n")
    );
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["steps"], 100);
    // The same drive as the rule policy the image was exported from.
    let (_, rules, _) = hwirl(&[
        "drive", "--style", "LM3", "--steps", "100", "--seed", "7", "--json",
    ]);
    let r: serde_json::Value = serde_json::from_str(&rules).unwrap();
    assert_eq!(v["lane_fraction"], r["lane_fraction"]);
    assert_eq!(v["collisions"], r["collisions"]);
    // A key that did not sign it: refused, one line.
    let other = dir.path().join("other");
    hwirl::image::write_key_pair(&other, &SigningKey::from_bytes(&[4; 32])).unwrap();
    let pubkey = other.join("hwirl.pub");
    let (ok, _, err) = hwirl(&[
        "drive",
        "--image",
        &img,
        "--pubkey",
        pubkey.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert_eq!(
        err,
        format!(
            "error: {img}: image check failed: image is signed for another key (its key hash differs from this public key's)\n"
        )
    );
}
