//! End to end: export, flash over loopback, boot, drive; and the host and the firmware
//! agree on every step.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::Duration;

use hwirl::TabularPolicy;
use hwirl::core::image::{
    EXAMPLE_SECRET_KEY, Header, PublicKey, SigningKey, example_public_key, sha256,
};
use hwirl::core::style::Style;
use hwirl::core::wire::{
    Boot, FrameDecoder, Info, MAX_FRAME_LEN, Refusal, Reply, Request, Response, Slot, SlotState,
    encode_frame,
};
use hwirl::read_image_policy;
use hwirl::{DriveConfig as HostDrive, SummaryJson, drive as host_drive};
use hwirl::{ExportInput, export_image};
use hwirl::{FlashError, FlashOptions, FlashReport, flash};
use hwirl_fw::sim::link::LinkFaults;
use hwirl_fw::sim::run::{DriveConfig, FlashModel, ServeConfig, drive, serve};

fn key() -> SigningKey {
    SigningKey::from_bytes(&EXAMPLE_SECRET_KEY)
}

/// Export `style`'s rule policy as a policy CSV, then the CSV as an image (the path a
/// learned policy takes).
fn export_style(dir: &Path, style: Style, seq: u32) -> PathBuf {
    let csv = dir.join(format!("{}-{seq}.csv", style.name()));
    TabularPolicy::from_policy(&style).write_csv(&csv).unwrap();
    let policy = TabularPolicy::read_csv(&csv).unwrap();
    let out = dir.join(format!("{}-{seq}.hwi", style.name()));
    export_image(
        &out,
        &ExportInput::policy_only(&policy, style.name(), seq),
        &key(),
    )
    .unwrap();
    out
}

/// A firmware serving `connections` connections on a free loopback port.
fn start_firmware(
    flash: &Path,
    faults: LinkFaults,
    connections: u32,
) -> (SocketAddr, JoinHandle<()>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let config = ServeConfig {
        flash: flash.to_path_buf(),
        key: example_public_key(),
        model: FlashModel::default(),
        faults,
        connections: Some(connections),
    };
    let handle = std::thread::spawn(move || {
        serve(&config, &listener, &mut std::io::sink()).unwrap();
    });
    (addr, handle)
}

fn flash_file(
    addr: SocketAddr,
    image: &Path,
    options: &FlashOptions,
) -> Result<FlashReport, FlashError> {
    let bytes = std::fs::read(image).unwrap();
    flash(addr, &bytes, options, &mut |_, _| {})
}

fn fw_drive(flash: &Path, key: PublicKey, ticks: u32, seed: u64) -> hwirl_fw::sim::run::DriveRun {
    drive(&DriveConfig {
        flash: flash.to_path_buf(),
        key,
        model: FlashModel::default(),
        ticks,
        seed,
    })
    .unwrap()
}

fn booted(report: &FlashReport) -> (Slot, u64, String, bool) {
    match &report.booted {
        Boot::Image {
            slot,
            sequence,
            style,
            confirmed,
        } => (*slot, *sequence, style.to_string(), *confirmed),
        Boot::Fallback => panic!("fallback booted"),
    }
}

#[test]
fn export_flash_boot_drive_and_the_telemetry_equals_the_host_drive() {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let lm3 = export_style(dir.path(), Style::LM3, 1);
    let mn = export_style(dir.path(), Style::MN, 2);
    let (addr, fw) = start_firmware(&flash_path, LinkFaults::default(), 2);
    let first = flash_file(addr, &lm3, &FlashOptions::default()).unwrap();
    assert_eq!(first.info.boot, Boot::Fallback);
    assert_eq!(booted(&first), (Slot::A, 1, "LM3".into(), true));
    let second = flash_file(addr, &mn, &FlashOptions::default()).unwrap();
    assert_eq!(second.info.slots[0], SlotState::Confirmed { sequence: 1 });
    assert_eq!(booted(&second), (Slot::B, 2, "MN".into(), true));
    assert_eq!(second.retransmissions, 0);
    fw.join().unwrap();

    // The firmware drives what it booted; the host drives the image file.
    for seed in [7, 8] {
        let run = fw_drive(&flash_path, example_public_key(), 12_000, seed);
        assert_eq!(run.telemetry.sequence, Some(2));
        let policy = read_image_policy(&mn, Some(&example_public_key()))
            .unwrap()
            .policy;
        let host = host_drive(
            &policy,
            &HostDrive {
                steps: 12_000,
                seed,
                ..HostDrive::default()
            },
        );
        let host_traj: Vec<_> = host
            .trajectory
            .iter()
            .map(|s| (s.state, s.action))
            .collect();
        assert_eq!(run.trajectory, host_traj);
        // Both print the core's one drive record: the same record, and so the same JSON
        // fields with the same values.
        assert_eq!(run.telemetry.drive, host.summary);
        let fw_json = serde_json::to_value(&run.telemetry).unwrap();
        let host_json = serde_json::to_value(SummaryJson::new("mn", seed, &host.summary)).unwrap();
        let record = serde_json::to_value(host.summary).unwrap();
        let fields = record.as_object().unwrap();
        assert_eq!(fields.len(), 5);
        for (field, value) in fields {
            assert_eq!(&fw_json[field], value, "{field}");
            assert_eq!(&host_json[field], value, "{field}");
        }
        assert_eq!(fw_json["seed"], host_json["seed"]);
        assert!(run.telemetry.lookups_per_second > 0.0);
        assert!(run.telemetry.firmware_state_bytes > 0);
    }
}

#[test]
fn an_image_with_a_projection_reports_its_style_deviation() {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let example = dir.path().join("example.hwi");
    std::fs::write(&example, include_bytes!("../../core/testdata/example.hwi")).unwrap();
    let (addr, fw) = start_firmware(&flash_path, LinkFaults::default(), 1);
    flash_file(addr, &example, &FlashOptions::default()).unwrap();
    fw.join().unwrap();
    let run = fw_drive(&flash_path, example_public_key(), 1200, 3);
    let d = run.telemetry.style_deviation.expect("a deviation");
    assert!(d.is_finite() && d >= 0.0);
    // And a firmware built for another key boots nothing from this flash.
    let other = SigningKey::from_bytes(&[3; 32]).verifying_key();
    assert_eq!(
        fw_drive(&flash_path, other, 10, 3).telemetry.boot,
        "fallback"
    );
}

/// On loopback an answer takes well under a millisecond (a Finish a few): short waits
/// keep the noisy tests quick.
fn noisy_options() -> FlashOptions {
    FlashOptions {
        timeout: Duration::from_millis(40),
        backoff: Duration::from_millis(1),
        max_backoff: Duration::from_millis(20),
        retries: 40,
        ..FlashOptions::default()
    }
}

#[test]
fn one_percent_corruption_and_one_percent_drops_still_flash_the_right_image() {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let lm3 = export_style(dir.path(), Style::LM3, 1);
    let rn = export_style(dir.path(), Style::RN, 2);
    let faults = LinkFaults {
        drop: 0.01,
        duplicate: 0.0,
        corrupt: 0.01,
        seed: 5,
    };
    let (addr, fw) = start_firmware(&flash_path, faults, 2);
    let r1 = flash_file(addr, &lm3, &noisy_options()).unwrap();
    let r2 = flash_file(addr, &rn, &noisy_options()).unwrap();
    fw.join().unwrap();
    println!(
        "retransmissions with 1% drops and 1% corruption: {} and {}",
        r1.retransmissions, r2.retransmissions
    );
    assert!(
        r1.retransmissions + r2.retransmissions > 0,
        "the faults were injected"
    );
    assert_eq!(booted(&r2), (Slot::B, 2, "RN".into(), true));
    let run = fw_drive(&flash_path, example_public_key(), 100, 1);
    assert_eq!(
        (run.telemetry.style.as_deref(), run.telemetry.sequence),
        (Some("RN"), Some(2))
    );
}

#[test]
fn duplicated_bytes_are_survived_too() {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let lm3 = export_style(dir.path(), Style::LM3, 1);
    let faults = LinkFaults {
        drop: 0.0,
        duplicate: 0.01,
        corrupt: 0.0,
        seed: 9,
    };
    let (addr, fw) = start_firmware(&flash_path, faults, 1);
    let r = flash_file(addr, &lm3, &noisy_options()).unwrap();
    fw.join().unwrap();
    assert_eq!(booted(&r), (Slot::A, 1, "LM3".into(), true));
}

/// A proxy that forwards host -> firmware bytes and cuts the connection after `cut` bytes.
fn cutting_proxy(target: SocketAddr, cut: usize) -> (SocketAddr, JoinHandle<()>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let handle = std::thread::spawn(move || {
        let (mut host, _) = listener.accept().unwrap();
        let mut fw = TcpStream::connect(target).unwrap();
        let mut back = fw.try_clone().unwrap();
        let mut host_w = host.try_clone().unwrap();
        let pump = std::thread::spawn(move || {
            let mut buf = [0u8; 256];
            while let Ok(n) = back.read(&mut buf) {
                if n == 0 || host_w.write_all(&buf[..n]).is_err() {
                    break;
                }
            }
        });
        let mut sent = 0;
        let mut buf = [0u8; 64];
        while sent < cut {
            let Ok(n) = host.read(&mut buf) else { break };
            if n == 0 {
                break;
            }
            let n = n.min(cut - sent);
            fw.write_all(&buf[..n]).unwrap();
            sent += n;
        }
        let _ = host.shutdown(std::net::Shutdown::Both);
        let _ = fw.shutdown(std::net::Shutdown::Both);
        pump.join().unwrap();
    });
    (addr, handle)
}

#[test]
fn a_flash_cut_half_way_resumes_where_it_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let lm3 = export_style(dir.path(), Style::LM3, 1);
    let (addr, fw) = start_firmware(&flash_path, LinkFaults::default(), 2);
    // Hello and Begin take about 60 bytes; 1200 bytes is two chunks and part of a third.
    let (proxy, p) = cutting_proxy(addr, 1200);
    let options = FlashOptions {
        timeout: Duration::from_millis(100),
        retries: 2,
        ..FlashOptions::default()
    };
    let err = flash_file(proxy, &lm3, &options).unwrap_err();
    assert!(
        matches!(err, FlashError::Io(_) | FlashError::Timeout { .. }),
        "{err}"
    );
    p.join().unwrap();
    let r = flash_file(addr, &lm3, &FlashOptions::default()).unwrap();
    fw.join().unwrap();
    assert_eq!(
        r.resumed_at, 1024,
        "resumed after the two chunks that got through"
    );
    assert_eq!(booted(&r), (Slot::A, 1, "LM3".into(), true));
}

#[test]
fn a_tampered_image_is_refused_over_the_wire_and_the_old_one_keeps_running() {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let lm3 = export_style(dir.path(), Style::LM3, 1);
    let mut bad = std::fs::read(export_style(dir.path(), Style::LA, 2)).unwrap();
    bad[1000] ^= 0x02;
    // The SHA256 TLV recomputed (it follows the TLV info and its entry header), the
    // signature left alone.
    let hashed = Header::read(&bad).unwrap().hashed_len();
    let hash = sha256(&bad[..hashed]);
    bad[hashed + 8..hashed + 40].copy_from_slice(&hash);
    let (addr, fw) = start_firmware(&flash_path, LinkFaults::default(), 2);
    flash_file(addr, &lm3, &FlashOptions::default()).unwrap();
    let err = flash(addr, &bad, &FlashOptions::default(), &mut |_, _| {}).unwrap_err();
    fw.join().unwrap();
    assert_eq!(
        err.to_string(),
        "the firmware refused finish: image refused: signature does not verify with this public key (wrong key or modified image)"
    );
    assert!(matches!(
        err,
        FlashError::Refused {
            refusal: Refusal::Image(_),
            ..
        }
    ));
    let run = fw_drive(&flash_path, example_public_key(), 10, 1);
    assert_eq!(
        (run.telemetry.slot.as_deref(), run.telemetry.sequence),
        (Some("A"), Some(1))
    );
}

/// A firmware built from other message definitions: it answers the hello with its own
/// schema hash, and the host refuses it.
#[test]
fn a_firmware_with_another_schema_is_refused_by_the_host() {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let fake = std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        let mut d = FrameDecoder::new();
        let mut buf = [0u8; 64];
        loop {
            let n = s.read(&mut buf).unwrap();
            for &b in &buf[..n] {
                if let Some(Ok(req)) = d.push::<Request>(b) {
                    let reply = Reply::Info(Info {
                        version: 1,
                        schema: 0x1234,
                        firmware: "old-fw".try_into().unwrap(),
                        key_id: [0; 8],
                        write_size: 4,
                        slot_capacity: 0,
                        slots: [SlotState::Empty; 2],
                        boot: Boot::Fallback,
                    });
                    let mut f = [0u8; MAX_FRAME_LEN];
                    let n = encode_frame(&Response { id: req.id, reply }, &mut f).unwrap();
                    s.write_all(&f[..n]).unwrap();
                    return;
                }
            }
        }
    });
    let err = flash(addr, &[0; 10], &FlashOptions::default(), &mut |_, _| {}).unwrap_err();
    fake.join().unwrap();
    assert!(
        matches!(
            err,
            FlashError::Mismatch {
                version: 1,
                schema: 0x1234
            }
        ),
        "{err}"
    );
    assert!(
        err.to_string().starts_with(
            "protocol mismatch: the firmware speaks version 1 (schema 0000000000001234)"
        )
    );
}

#[test]
fn the_host_only_talks_to_loopback() {
    let err = flash(
        "10.0.0.1:7878".parse().unwrap(),
        &[0; 10],
        &FlashOptions::default(),
        &mut |_, _| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("only loopback addresses"), "{err}");
}
