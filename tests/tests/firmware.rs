//! End to end: export, flash over SMP (UDP and a pseudo-terminal), boot, drive; the host
//! and the firmware agree on every step; and the findings of issue 14 stay fixed.
//!
//! Each test's firmware listens on its own loopback address (127.0.14.x), port 1337.

use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hwirl::core::image::{
    EXAMPLE_SECRET_KEY, Header, ImageVersion, PublicKey, SigningKey, ValidImage,
    example_public_key, sha256,
};
use hwirl::core::style::Style;
use hwirl::core::wire::image_digest;
use hwirl::core::wire::smp::{BUF_SIZE, Request, Response, Upload, rc};
use hwirl::demo::read_image_policy;
use hwirl::demo::{DriveConfig as HostDrive, SummaryJson, drive as host_drive};
use hwirl::flash::{FlashConfig, FlashError, FlashReport, Target, flash};
use hwirl::image::{ExportInput, export_image};
use hwirl::policy::TabularPolicy;
use hwirl_fw::sim::flash::OpenError;
use hwirl_fw::sim::link::LinkFaults;
use hwirl_fw::sim::run::{
    DriveConfig, FlashModel, ServeConfig, SimError, Transport, drive, firmware_key, serve,
};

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
    // Version 0.0.0+SEQ: SMP reports it as `0.0.0.SEQ`.
    let input = ExportInput {
        version: ImageVersion::new(0, 0, 0, seq),
        ..ExportInput::policy_only(&policy, style.name(), seq)
    };
    export_image(&out, &input, &key()).unwrap();
    out
}

/// MCUboot's image hash (its SHA256 TLV): what `image state-read` reports.
fn image_hash(path: &Path) -> [u8; 32] {
    let bytes = std::fs::read(path).unwrap();
    *ValidImage::validate_unauthenticated(&bytes)
        .unwrap()
        .contents()
        .hash()
}

/// The log lines of a firmware, sent over a channel as they are written.
struct Log(mpsc::Sender<String>, Vec<u8>);

impl Write for Log {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.1.extend_from_slice(b);
        while let Some(i) = self.1.iter().position(|&c| c == b'\n') {
            let line: Vec<u8> = self.1.drain(..=i).collect();
            let _ = self
                .0
                .send(String::from_utf8_lossy(&line).trim().to_string());
        }
        Ok(b.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn config(flash: &Path, transport: Transport, faults: LinkFaults, resets: u32) -> ServeConfig {
    ServeConfig {
        flash: flash.to_path_buf(),
        key: example_public_key(),
        dev_key: false,
        model: FlashModel::default(),
        faults,
        transport,
        resets: Some(resets),
    }
}

/// A firmware serving `resets` resets; returns its log and its thread.
fn start(config: ServeConfig) -> (mpsc::Receiver<String>, JoinHandle<Result<(), SimError>>) {
    let (tx, rx) = mpsc::channel();
    let handle = std::thread::spawn(move || serve(&config, &mut Log(tx, Vec::new())));
    (rx, handle)
}

/// Wait for the log line starting with `prefix`; returns the rest of it.
fn wait_for(log: &mpsc::Receiver<String>, prefix: &str) -> String {
    loop {
        let line = log
            .recv_timeout(Duration::from_secs(20))
            .expect("the firmware logs");
        if let Some(rest) = line.strip_prefix(prefix) {
            return rest.to_string();
        }
    }
}

/// A firmware on UDP `addr`, ready.
fn start_udp(
    flash: &Path,
    addr: &str,
    faults: LinkFaults,
    resets: u32,
) -> (Target, JoinHandle<Result<(), SimError>>) {
    let addr: SocketAddr = addr.parse().unwrap();
    let (log, handle) = start(config(flash, Transport::Udp(addr), faults, resets));
    wait_for(&log, "hwirl-fw: SMP over UDP on ");
    (Target::Udp(addr), handle)
}

fn flash_file(
    target: &Target,
    image: &Path,
    options: &FlashConfig,
) -> Result<FlashReport, FlashError> {
    let bytes = std::fs::read(image).unwrap();
    flash(target, &bytes, options, &mut |_, _| {})
}

fn fw_drive(flash: &Path, key: PublicKey, ticks: u32, seed: u64) -> hwirl_fw::sim::run::DriveRun {
    drive(&DriveConfig {
        flash: flash.to_path_buf(),
        key,
        model: FlashModel::default(),
        ticks,
        seed,
        record_trajectory: true,
        traffic: hwirl::core::highway::TrafficModel::DEFAULT,
        replan: None,
    })
    .unwrap()
}

/// The running image's version and hash, and whether it is confirmed.
fn running(report: &FlashReport) -> (String, [u8; 32], bool) {
    let s = report.active().expect("an image runs");
    (s.version.to_string(), s.hash, s.confirmed)
}

#[test]
fn export_flash_boot_drive_and_the_telemetry_equals_the_host_drive() {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let lm3 = export_style(dir.path(), Style::LM3, 1);
    let mn = export_style(dir.path(), Style::MN, 2);
    let (target, fw) = start_udp(&flash_path, "127.0.14.1:1337", LinkFaults::default(), 2);
    let first = flash_file(&target, &lm3, &FlashConfig::default()).unwrap();
    let lm3_hash = image_hash(&lm3);
    assert_eq!(running(&first), ("0.0.0.1".into(), lm3_hash, true));
    let second = flash_file(&target, &mn, &FlashConfig::default()).unwrap();
    let mn_hash = image_hash(&mn);
    assert_eq!(running(&second), ("0.0.0.2".into(), mn_hash, true));
    assert_eq!(second.states.len(), 2, "{:?}", second.states);
    assert_eq!(second.retransmissions, 0);
    fw.join().unwrap().unwrap();

    // The firmware drives what it booted; the host drives the image file.
    for seed in [7, 8] {
        let run = fw_drive(&flash_path, example_public_key(), 12_000, seed);
        assert_eq!(run.telemetry.sequence, Some(2));
        assert_eq!(run.telemetry.slot.as_deref(), Some("B"));
        let policy = read_image_policy(&mn, Some(&example_public_key()))
            .unwrap()
            .policy;
        let host = host_drive(&policy, &HostDrive::new(12_000, seed));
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
    let (target, fw) = start_udp(&flash_path, "127.0.14.2:1337", LinkFaults::default(), 1);
    flash_file(&target, &example, &FlashConfig::default()).unwrap();
    fw.join().unwrap().unwrap();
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

/// On loopback an answer takes well under a millisecond: short waits keep the noisy tests
/// quick.
fn noisy_options() -> FlashConfig {
    FlashConfig::default()
        .with_timeout(Duration::from_millis(100))
        .with_backoff(Duration::from_millis(1), Duration::from_millis(20))
        .with_retries(40)
}

#[test]
fn dropped_datagrams_still_flash_the_right_image() {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let lm3 = export_style(dir.path(), Style::LM3, 1);
    let rn = export_style(dir.path(), Style::RN, 2);
    let faults = LinkFaults {
        drop: 0.2,
        duplicate: 0.0,
        corrupt: 0.0,
        seed: 5,
    };
    let (target, fw) = start_udp(&flash_path, "127.0.14.3:1337", faults, 2);
    let r1 = flash_file(&target, &lm3, &noisy_options()).unwrap();
    let r2 = flash_file(&target, &rn, &noisy_options()).unwrap();
    fw.join().unwrap().unwrap();
    println!(
        "retransmissions with 20% datagram drops: {} and {}",
        r1.retransmissions, r2.retransmissions
    );
    assert!(
        r1.retransmissions + r2.retransmissions > 0,
        "the faults were injected"
    );
    let run = fw_drive(&flash_path, example_public_key(), 100, 1);
    assert_eq!(
        (run.telemetry.style.as_deref(), run.telemetry.sequence),
        (Some("RN"), Some(2))
    );
}

/// Flash LM3's image into a fresh firmware serving one reset on a pseudo-terminal with
/// `faults`; returns the client's report and the firmware's log.
fn flash_lm3_over_pty(faults: LinkFaults) -> (FlashReport, mpsc::Receiver<String>) {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let lm3 = export_style(dir.path(), Style::LM3, 1);
    let (log, fw) = start(config(&flash_path, Transport::SerialPty, faults, 1));
    let pty = wait_for(&log, "hwirl-fw: SMP serial on ");
    let r = flash_file(&Target::Serial(pty.into()), &lm3, &noisy_options()).unwrap();
    fw.join().unwrap().unwrap();
    (r, log)
}

#[test]
fn flashing_over_a_noisy_pseudo_terminal() {
    let faults = LinkFaults {
        drop: 0.0,
        // About one fault per 1,000 bytes each way: several frames are damaged.
        duplicate: 0.0005,
        corrupt: 0.0005,
        seed: 9,
    };
    let (r, log) = flash_lm3_over_pty(faults);
    assert_eq!(running(&r).0, "0.0.0.1");
    // The faults happened, and the client recovered from them by sending again.
    let counts: Vec<u64> = log
        .try_iter()
        .find_map(|line| {
            let rest = line.strip_prefix("hwirl-fw: link faults dropped ")?;
            Some(
                rest.split(|c: char| !c.is_ascii_digit())
                    .filter(|n| !n.is_empty())
                    .map(|n| n.parse().unwrap())
                    .collect(),
            )
        })
        .expect("the firmware reports the faults it injected");
    println!(
        "faults (dropped, duplicated, corrupted): {counts:?}; retransmissions: {}",
        r.retransmissions
    );
    assert_eq!(counts.len(), 3, "{counts:?}");
    assert!(
        counts[1] + counts[2] > 0,
        "no byte was duplicated or corrupted: {counts:?}"
    );
    assert!(r.retransmissions > 0, "the client never sent again");
}

/// A relay between one client and the firmware that forwards the first `pass` requests
/// and drops the rest until `heal` is sent; the firmware sees one client (the relay).
fn relay(target: SocketAddr, pass: usize) -> (SocketAddr, mpsc::Sender<()>) {
    let front = UdpSocket::bind("127.0.0.1:0").unwrap();
    let back = UdpSocket::bind("127.0.0.1:0").unwrap();
    back.connect(target).unwrap();
    back.set_read_timeout(Some(Duration::from_millis(5)))
        .unwrap();
    front
        .set_read_timeout(Some(Duration::from_millis(5)))
        .unwrap();
    let addr = front.local_addr().unwrap();
    let (heal, healed) = mpsc::channel();
    std::thread::spawn(move || {
        let (mut seen, mut client, mut ok, mut pass) = (0, None, true, pass);
        let mut buf = [0u8; 4096];
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(30) {
            if healed.try_recv().is_ok() {
                ok = true;
                pass = usize::MAX;
            }
            if let Ok((n, from)) = front.recv_from(&mut buf) {
                client = Some(from);
                seen += 1;
                if seen > pass && pass > 0 && ok {
                    ok = false;
                }
                if ok {
                    back.send(&buf[..n]).unwrap();
                }
            }
            if let (Ok(n), Some(c)) = (back.recv(&mut buf), client) {
                front.send_to(&buf[..n], c).unwrap();
            }
        }
    });
    (addr, heal)
}

#[test]
fn an_interrupted_upload_resumes_and_completes() {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let lm3 = export_style(dir.path(), Style::LM3, 1);
    let (target, fw) = start_udp(&flash_path, "127.0.14.4:1337", LinkFaults::default(), 1);
    let Target::Udp(fw_addr) = target else {
        unreachable!()
    };
    // Parameters and the first chunk get through, then nothing.
    let (relay_addr, heal) = relay(fw_addr, 2);
    let options = FlashConfig::default()
        .with_timeout(Duration::from_millis(50))
        .with_retries(2);
    let err = flash_file(&Target::Udp(relay_addr), &lm3, &options).unwrap_err();
    assert!(matches!(err, FlashError::Timeout { .. }), "{err}");
    heal.send(()).unwrap();
    let r = flash_file(&Target::Udp(relay_addr), &lm3, &FlashConfig::default()).unwrap();
    fw.join().unwrap().unwrap();
    assert_eq!(running(&r).0, "0.0.0.1");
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
    let (target, fw) = start_udp(&flash_path, "127.0.14.5:1337", LinkFaults::default(), 2);
    flash_file(&target, &lm3, &FlashConfig::default()).unwrap();
    let err = flash(&target, &bad, &FlashConfig::default(), &mut |_, _| {}).unwrap_err();
    // Stop the firmware (its one reset) to read its flash.
    let mut packet = [0u8; 64];
    let n = Request::Reset.encode(1, &mut packet).unwrap();
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    let Target::Udp(a) = target else {
        unreachable!()
    };
    s.send_to(&packet[..n], a).unwrap();
    fw.join().unwrap().unwrap();
    assert_eq!(
        err.to_string(),
        "the firmware refused the upload: image refused: signature does not verify with this public key (wrong key or modified image) (SMP rc 11)"
    );
    assert!(matches!(
        err,
        FlashError::Refused {
            rc: rc::EACCESSDENIED,
            ..
        }
    ));
    let run = fw_drive(&flash_path, example_public_key(), 10, 1);
    assert_eq!(
        (run.telemetry.slot.as_deref(), run.telemetry.sequence),
        (Some("A"), Some(1))
    );
}

/// Finding: one idle client blocked every flash. Over UDP a client that began an upload
/// and went silent, or never reads its answers, holds nothing but its upload: others
/// are answered at once.
#[test]
fn an_idle_or_non_reading_client_blocks_nobody() {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let lm3 = std::fs::read(export_style(dir.path(), Style::LM3, 1)).unwrap();
    let (target, fw) = start_udp(&flash_path, "127.0.14.6:1337", LinkFaults::default(), 1);
    let Target::Udp(addr) = target.clone() else {
        unreachable!()
    };
    // The idle client: begins an upload, then floods requests and never reads.
    let idle = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut packet = vec![0u8; BUF_SIZE];
    let u = Upload {
        image: 0,
        off: 0,
        data: &lm3[..512],
        len: Some(lm3.len() as u32),
        sha: Some(image_digest(&lm3)),
        upgrade: false,
    };
    let n = Request::Upload(u).encode(1, &mut packet).unwrap();
    idle.send_to(&packet[..n], addr).unwrap();
    let n = Request::StateRead.encode(2, &mut packet).unwrap();
    for _ in 0..200 {
        let _ = idle.send_to(&packet[..n], addr);
    }
    // Another client is answered at once, and told the upload is someone else's.
    let other = UdpSocket::bind("127.0.0.1:0").unwrap();
    other.connect(addr).unwrap();
    other
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let n = Request::Echo { d: "still there?" }
        .encode(9, &mut packet)
        .unwrap();
    let t = Instant::now();
    other.send(&packet[..n]).unwrap();
    let mut answer = [0u8; 256];
    loop {
        let m = other.recv(&mut answer).unwrap();
        let (h, r) = Response::decode(&answer[..m]).unwrap();
        if h.seq == 9 {
            assert_eq!(r, Response::Echo { r: "still there?" });
            break;
        }
    }
    assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
    // No waiting for the session to close: the busy answer itself is what is checked (a
    // patient client waits it out: flash_client.rs).
    let quick = FlashConfig::default()
        .with_timeout(Duration::from_millis(300))
        .with_retries(1)
        .with_busy_wait(Duration::ZERO);
    let err = flash(&target, &lm3, &quick, &mut |_, _| {}).unwrap_err();
    assert!(
        matches!(err, FlashError::Refused { rc: rc::EBUSY, .. }),
        "{err}"
    );
    let n = Request::Reset.encode(3, &mut packet).unwrap();
    other.send(&packet[..n]).unwrap();
    fw.join().unwrap().unwrap();
}

/// Issue 25: on a serial line that loses bytes, a frame of a whole buffer is almost never
/// delivered (at 0.4% of the bytes lost each way, an upload in whole-buffer frames fails
/// after its 40 retries); the client halves its upload chunks after repeated losses and
/// gets through.
#[test]
fn a_lossy_serial_line_flashes_with_shrunk_frames() {
    let faults = LinkFaults {
        drop: 0.004,
        duplicate: 0.0,
        corrupt: 0.0,
        seed: 3,
    };
    let (r, _) = flash_lm3_over_pty(faults);
    println!(
        "0.4% byte drops: chunks {} -> {} bytes, {} retransmissions",
        r.first_chunk, r.min_chunk, r.retransmissions
    );
    assert_eq!(running(&r).0, "0.0.0.1");
    assert!(r.min_chunk < r.first_chunk, "{r:?}");
}

/// Findings: two `serve` processes on one flash file accepted a rollback (now the file
/// is locked), and `serve` without `--pubkey` silently trusted the development key.
#[test]
fn a_second_firmware_on_one_flash_and_a_missing_key_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let flash_path = dir.path().join("flash.bin");
    let (target, fw) = start_udp(&flash_path, "127.0.14.9:1337", LinkFaults::default(), 1);
    let second = config(
        &flash_path,
        Transport::Udp("127.0.14.10:1337".parse().unwrap()),
        LinkFaults::default(),
        1,
    );
    let err = serve(&second, &mut std::io::sink()).unwrap_err();
    assert!(
        matches!(err, SimError::Open(OpenError::Locked { .. })),
        "{err}"
    );
    assert!(
        err.to_string().contains("in use by another hwirl-fw"),
        "{err}"
    );
    let Target::Udp(a) = target else {
        unreachable!()
    };
    let mut packet = [0u8; 16];
    let n = Request::Reset.encode(1, &mut packet).unwrap();
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .send_to(&packet[..n], a)
        .unwrap();
    fw.join().unwrap().unwrap();
    // Without a key, only with --dev-key (and then it says so).
    let err = firmware_key(None, false).unwrap_err();
    assert!(err.to_string().contains("--dev-key"), "{err}");
    assert!(firmware_key(None, true).unwrap().1);
}

#[test]
fn the_host_only_talks_to_loopback() {
    let err = flash(
        &Target::Udp("10.0.0.1:1337".parse().unwrap()),
        &[0; 10],
        &FlashConfig::default(),
        &mut |_, _| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("only loopback addresses"), "{err}");
}
