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
    let (ok, _, err) = fw(&[
        "serve",
        "--flash",
        flash,
        "--dev-key",
        "--udp",
        "10.1.2.3:7878",
    ]);
    assert!(!ok);
    assert_eq!(
        err,
        "error: 10.1.2.3:7878: the simulator only listens on loopback addresses (127.0.0.0/8, ::1)\n"
    );
    let short = dir.path().join("short.bin");
    std::fs::write(&short, [0xff; 100]).unwrap();
    let (ok, _, err) = fw(&[
        "drive",
        "--flash",
        short.to_str().unwrap(),
        "--dev-key",
        "--ticks",
        "10",
    ]);
    assert!(!ok);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("100 bytes, expected a flash file of 925696 bytes"),
        "{err}"
    );
    let key = dir.path().join("bad.pub");
    std::fs::write(&key, "xyz\n").unwrap();
    let (ok, _, err) = fw(&["drive", "--flash", flash, "--pubkey", key.to_str().unwrap()]);
    assert!(!ok);
    assert!(
        err.ends_with("bad.pub: not a PEM key file (expected `-----BEGIN PUBLIC KEY-----` or `-----BEGIN PRIVATE KEY-----`, as `hwirl keygen` and `imgtool keygen -t ed25519` write)\n"),
        "{err}"
    );
    let (ok, _, err) = fw(&["drive", "--flash", flash, "--write-size", "3"]);
    assert!(
        !ok && err.contains("expected 1, 4 or 8, found `3`"),
        "{err}"
    );
}

/// Assert `hwirl-fw args` fails with status `code` and one stderr line containing every
/// fragment.
fn fails_with(args: &[&str], code: i32, fragments: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_hwirl-fw"))
        .args(args)
        .output()
        .unwrap();
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(code), "hwirl-fw {args:?}: {err}");
    assert_eq!(
        err.lines().count(),
        1,
        "hwirl-fw {args:?}: not one line:\n{err}"
    );
    assert!(err.starts_with("error: "), "{err}");
    for f in fragments {
        assert!(err.contains(f), "hwirl-fw {args:?}: `{err}` lacks `{f}`");
    }
}

/// Every class of bad input to `hwirl-fw`: one line naming what and where, status 2 for
/// a usage error, 1 for a bad file or address.
#[test]
fn every_bad_input_is_a_one_line_error_naming_what_and_where() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    let flash = p("flash.bin");
    // Usage errors: clap's message on one line.
    fails_with(
        &["serve", "--flash", &flash, "--udp", "nonsense"],
        2,
        &[
            "invalid value 'nonsense' for '--udp <ADDR:PORT>'",
            "(see --help)",
        ],
    );
    fails_with(
        &["serve", "--flash", &flash],
        2,
        &["required arguments were not provided: --udp <ADDR:PORT>"],
    );
    fails_with(
        &["drive", "--flash", &flash, "--erased", "7f"],
        2,
        &["'--erased <ERASED>': expected ff or 00, found `7f`"],
    );
    fails_with(
        &["drive", "--flash", &flash, "--write-size", "3"],
        2,
        &["expected 1, 4 or 8, found `3`"],
    );
    fails_with(
        &[
            "serve",
            "--flash",
            &flash,
            "--udp",
            "127.0.0.1:0",
            "--link-drop",
            "2",
        ],
        2,
        &["'--link-drop <LINK_DROP>': expected a number in [0, 1], found 2"],
    );
    fails_with(&["drive", "--flash", &flash, "--ticks", "-3"], 2, &["'-3'"]);
    fails_with(&["flash", "x.hwi"], 2, &["unrecognized subcommand 'flash'"]);
    // Addresses: not loopback, or in use.
    for addr in ["10.1.2.3:7878", "0.0.0.0:7878", "[::]:7878"] {
        fails_with(
            &["serve", "--flash", &flash, "--dev-key", "--udp", addr],
            1,
            &[
                addr,
                "only listens on loopback addresses (127.0.0.0/8, ::1)",
            ],
        );
    }
    let taken = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    fails_with(
        &["serve", "--flash", &flash, "--dev-key", "--udp", &addr],
        1,
        &[&format!("cannot listen on udp {addr}: "), "in use"],
    );
    // Finding: `serve` without a key silently trusted the development key.
    fails_with(
        &["serve", "--flash", &flash, "--udp", "127.0.0.1:0"],
        1,
        &["no public key: give --pubkey KEY.pub (or --dev-key"],
    );
    // An existing empty flash file is refused, not re-initialised.
    std::fs::write(p("empty.bin"), b"").unwrap();
    fails_with(
        &["drive", "--flash", &p("empty.bin"), "--dev-key"],
        1,
        &["empty.bin: 0 bytes, expected a flash file of 925696 bytes"],
    );
    assert_eq!(std::fs::metadata(p("empty.bin")).unwrap().len(), 0);
    // Flash files: the wrong size (named once), a folder, a missing folder.
    std::fs::write(p("short.bin"), [0xff; 100]).unwrap();
    for sub in [
        &["drive", "--flash", &p("short.bin"), "--dev-key"][..],
        &[
            "serve",
            "--flash",
            &p("short.bin"),
            "--dev-key",
            "--udp",
            "127.0.0.1:0",
        ],
    ] {
        fails_with(
            sub,
            1,
            &["short.bin: 100 bytes, expected a flash file of 925696 bytes"],
        );
        let (_, _, err) = fw(sub);
        assert_eq!(err.matches("short.bin").count(), 1, "{err}");
    }
    std::fs::create_dir(p("folder")).unwrap();
    fails_with(
        &["drive", "--flash", &p("folder"), "--dev-key"],
        1,
        &["folder: not a regular file"],
    );
    let (_, _, err) = fw(&["drive", "--flash", &p("folder"), "--dev-key"]);
    assert_eq!(
        err.matches("not a regular file").count(),
        1,
        "said twice: {err}"
    );
    fails_with(
        &["drive", "--flash", &p("missing/flash.bin"), "--dev-key"],
        1,
        &["missing/flash.bin: No such file or directory"],
    );
    // Public key files: missing, not PEM (the old hex form), a secret key, a weak key.
    fails_with(
        &["drive", "--flash", &flash, "--pubkey", &p("none.pub")],
        1,
        &["none.pub: cannot read: No such file or directory"],
    );
    std::fs::write(p("hex.pub"), "zz".repeat(32)).unwrap();
    fails_with(
        &["drive", "--flash", &flash, "--pubkey", &p("hex.pub")],
        1,
        &["hex.pub: not a PEM key file"],
    );
    std::fs::write(
        p("hwirl.key"),
        include_str!("../../core/testdata/example.pem"),
    )
    .unwrap();
    fails_with(
        &[
            "serve",
            "--flash",
            &flash,
            "--udp",
            "127.0.0.1:0",
            "--pubkey",
            &p("hwirl.key"),
        ],
        1,
        &[
            "hwirl.key: this is a secret key; give the public key (`hwirl.pub`, or `imgtool getpub --encoding pem -k KEY`)",
        ],
    );
    // The identity point (y = 1) is a valid encoding of a small-order point.
    std::fs::write(
        p("weak.pub"),
        "-----BEGIN PUBLIC KEY-----\nMCowBQYDK2VwAyEAAQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA=\n-----END PUBLIC KEY-----\n",
    )
    .unwrap();
    fails_with(
        &["drive", "--flash", &flash, "--pubkey", &p("weak.pub")],
        1,
        &["weak.pub: a weak (small-order) Ed25519 key"],
    );
    // None of the failures created the flash file.
    assert!(!dir.path().join("flash.bin").exists());
}

#[test]
fn an_empty_flash_drives_the_fallback_and_reports_it() {
    let dir = tempfile::tempdir().unwrap();
    let flash = dir.path().join("flash.bin");
    let flash = flash.to_str().unwrap();
    let (ok, out, err) = fw(&[
        "drive",
        "--flash",
        flash,
        "--dev-key",
        "--ticks",
        "2000",
        "--seed",
        "3",
    ]);
    assert!(ok, "{err}");
    // The development key is never silent.
    assert!(
        err.contains("WARNING: images are checked against the development key"),
        "{err}"
    );
    assert!(
        out.starts_with("booted: no valid image: fallback policy"),
        "{out}"
    );
    assert!(out.contains("2000 steps, 0 collisions"), "{out}");
    assert_eq!(std::fs::metadata(flash).unwrap().len(), 925_696);
    let (ok, out, _) = fw(&[
        "drive",
        "--flash",
        flash,
        "--dev-key",
        "--ticks",
        "50",
        "--json",
    ]);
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

#[test]
fn a_drive_longer_than_the_budget_is_a_usage_error() {
    // It asked for 21.5 GB of trajectory before the first step.
    let (ok, _, err) = fw(&["drive", "--flash", "f.bin", "--ticks", "4294967295"]);
    assert!(!ok);
    assert_eq!(
        err,
        "error: invalid value '4294967295' for '--ticks <TICKS>': 4294967295 steps is outside \
         1..=5000000 (the limit of a drive) (see --help)\n"
    );
}
