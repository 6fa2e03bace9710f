//! The statistics group through `Firmware::handle`, and the vehicle driving while it is
//! managed (`sim::main_loop::run`) over real UDP.

use std::net::{SocketAddr, UdpSocket};
use std::string::String;
use std::time::{Duration, Instant};

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::image::{EXAMPLE_SECRET_KEY, MAX_IMAGE_LEN, SigningKey};
use hwirl_core::simulator::DriveSummary;
use hwirl_core::style::Style;
use hwirl_core::wire::image_digest;
use hwirl_core::wire::smp::stats::{FIRMWARE, GROUPS};
use hwirl_core::wire::smp::{BUF_SIZE, Request, Response, Upload, rc};

use super::*;
use crate::control::CONTROL_PERIOD_US;
use crate::firmware::{SECTORS, WearCounter};
use crate::layout::{ERASE_SIZE, slot_start};
use crate::sim::link::LinkFaults;
use crate::sim::main_loop::{RunConfig, run};
use crate::sim::run::FlashModel;

fn clock() -> FakeClock {
    FAST
}

/// The fields of statistics group `name`, read through `handle`.
fn stat_group<F: NorFlash>(fw: &mut Firmware<F>, name: &str, buf: &mut [u8]) -> Vec<(String, u64)> {
    let mut packet = [0u8; BUF_SIZE];
    let n = Request::StatGroup { name }.encode(1, &mut packet).unwrap();
    let mut out = [0u8; BUF_SIZE];
    let a = fw.handle(&packet[..n], 9, &mut out, buf, &mut clock());
    match Response::decode(&out[..a.len]).unwrap().1 {
        Response::Stats(g) => {
            assert_eq!(g.name, name);
            g.fields.iter().map(|(k, v)| (k.to_string(), *v)).collect()
        }
        other => panic!("not a group: {other:?}"),
    }
}

fn field(fields: &[(String, u64)], name: &str) -> u64 {
    fields.iter().find(|f| f.0 == name).map(|f| f.1).unwrap()
}

#[test]
fn erases_are_counted_per_sector() {
    let mut flash = WearCounter::new(SimFlash::<4>::in_memory(FLASH_LEN, 0xff, 1));
    let e = ERASE_SIZE as u32;
    flash.erase(2 * e, 5 * e).unwrap();
    flash.erase(3 * e, 4 * e).unwrap();
    assert_eq!(&flash.erases()[..6], &[0, 0, 1, 2, 1, 0]);
    assert_eq!(flash.totals(), (4, 2));
    assert_eq!(flash.erases().len(), SECTORS);
}

#[test]
fn statistics_list_the_groups_and_count_boots_refusals_erases_and_the_drive() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[]), &mut buf);
    let mut packet = [0u8; BUF_SIZE];
    let n = Request::StatList.encode(1, &mut packet).unwrap();
    let mut out = [0u8; BUF_SIZE];
    let a = fw.handle(&packet[..n], 9, &mut out, &mut buf, &mut clock());
    let Response::StatList(names) = Response::decode(&out[..a.len]).unwrap().1 else {
        panic!("not a list")
    };
    assert_eq!(names.as_slice(), &GROUPS);
    drop(names);

    let before = stat_group(&mut fw, FIRMWARE, &mut buf);
    assert_eq!(field(&before, "boots"), 1);
    assert_eq!(field(&before, "flash_erases"), 0);
    let mut host = Host::new();
    let lm3 = image(Style::LM3, 1);
    assert!(matches!(
        host.update(&mut fw, &lm3, &mut buf),
        Outcome::Booted(_)
    ));
    let mut bad = image(Style::MN, 2);
    bad[600] ^= 1;
    assert!(matches!(
        host.update(&mut fw, &bad, &mut buf),
        Outcome::Refused(..)
    ));
    let s = stat_group(&mut fw, FIRMWARE, &mut buf);
    assert_eq!(field(&s, "boots"), 2);
    assert_eq!(field(&s, "refused_uploads"), 1);
    assert_eq!(field(&s, "security_counter"), 1);
    let erases = fw.erases();
    let total: u64 = erases.iter().map(|&n| u64::from(n)).sum();
    assert_eq!(field(&s, "flash_erases"), total);
    assert_eq!(
        field(&s, "max_sector_erases"),
        u64::from(*erases.iter().max().unwrap())
    );
    // Both uploads erased the start of their slot.
    for slot in Slot::ALL {
        assert!(erases[slot_start(slot) as usize / ERASE_SIZE] >= 1);
    }

    // The drive, as the control loop reports it.
    let drive = stat_group(&mut fw, "drive", &mut buf);
    assert_eq!(field(&drive, "steps"), 0);
    assert!(drive.iter().all(|f| f.0 != "style_dev_ppm"));
    let mut summary = DriveSummary::new();
    let mut c = crate::control::Controller::new(Pilot::Fallback, Default::default(), 5);
    for _ in 0..300 {
        c.step();
    }
    summary.merge(c.summary());
    fw.report_drive(&summary, Some(0.25));
    let drive = stat_group(&mut fw, "drive", &mut buf);
    assert_eq!(field(&drive, "steps"), 300);
    assert_eq!(field(&drive, "collisions"), u64::from(summary.collisions()));
    let [l0, _, _, _, l4] = summary.lane_steps();
    assert_eq!(field(&drive, "off_road_steps"), u64::from(l0 + l4));
    assert_eq!(field(&drive, "style_dev_ppm"), 250_000);

    let mut packet = [0u8; BUF_SIZE];
    let n = Request::StatGroup {
        name: "smp_svr_stats",
    }
    .encode(1, &mut packet)
    .unwrap();
    let a = fw.handle(&packet[..n], 9, &mut out, &mut buf, &mut clock());
    assert!(matches!(
        Response::decode(&out[..a.len]).unwrap().1,
        Response::Error { rc: rc::ENOENT, .. }
    ));
}

/// The format's largest image ([`hwirl_core::image::write_largest_image`]) with sequence
/// and version `seq`.
fn largest_image(seq: u32) -> Vec<u8> {
    let mut codes = std::vec![0i8; hwirl_core::image::LARGEST_IMAGE_CODES];
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let n = hwirl_core::image::write_largest_image(&mut buf, &mut codes, &key, seq).unwrap();
    assert_eq!(n, MAX_IMAGE_LEN);
    buf.truncate(n);
    buf
}

/// A vehicle on UDP `addr` (and the pty with `serial_pty`) that stops after one reset.
fn vehicle(dir: &std::path::Path, addr: SocketAddr, serial_pty: bool) -> RunConfig {
    RunConfig {
        flash: dir.join("flash.bin"),
        key: example_public_key(),
        dev_key: false,
        model: FlashModel::default(),
        faults: LinkFaults::default(),
        udp: Some(addr),
        serial_pty,
        seed: 7,
        resets: Some(1),
        traffic: hwirl_core::highway::TrafficModel::DEFAULT,
        replan: None,
    }
}

/// An SMP client over UDP.
struct Udp(UdpSocket, u8);

impl Udp {
    fn to(addr: SocketAddr) -> Udp {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket.connect(addr).unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(250)))
            .unwrap();
        Udp(socket, 0)
    }

    fn send(&mut self, r: Request<'_>) -> Option<Vec<u8>> {
        self.1 = self.1.wrapping_add(1);
        let mut packet = [0u8; BUF_SIZE];
        let n = r.encode(self.1, &mut packet).unwrap();
        let mut answer = [0u8; BUF_SIZE];
        for _ in 0..20 {
            // Refused until the vehicle has bound its port: sent again.
            if self.0.send(&packet[..n]).is_err() {
                std::thread::sleep(Duration::from_millis(100));
                continue;
            }
            match self.0.recv(&mut answer) {
                Ok(m) if Response::decode(&answer[..m]).is_ok_and(|(h, _)| h.seq == self.1) => {
                    return Some(answer[..m].to_vec());
                }
                Ok(_) => {}
                Err(_) => std::thread::sleep(Duration::from_millis(100)),
            }
        }
        None
    }

    fn steps(&mut self) -> u64 {
        field(&self.group("drive"), "steps")
    }

    /// The fields of statistics group `name`.
    fn group(&mut self, name: &str) -> Vec<(String, u64)> {
        let a = self.send(Request::StatGroup { name }).unwrap();
        let Response::Stats(g) = Response::decode(&a).unwrap().1 else {
            panic!("not a group")
        };
        g.fields.iter().map(|(k, v)| (k.to_string(), *v)).collect()
    }
}

/// Finding (issue 25 §2): `serve` managed and `drive` drove; a vehicle does both. Over
/// real UDP, the largest image is uploaded, marked for a test and the vehicle reset while
/// the car drives: the steps go on at their period through the upload (none overruns
/// it), the new image drives after the reset, and the drive continues.
#[test]
fn the_car_drives_at_its_period_while_the_largest_image_is_uploaded_and_swapped_at_reset() {
    let dir = tempfile::tempdir().unwrap();
    let addr: SocketAddr = "127.0.25.1:1337".parse().unwrap();
    let config = vehicle(dir.path(), addr, false);
    let vehicle = std::thread::spawn(move || run(&config, &mut std::io::sink()));
    let mut client = Udp::to(addr);
    let img = largest_image(3);
    let start = Instant::now();
    let s0 = client.steps();
    let mut off = 0usize;
    while off < img.len() {
        let end = (off + 1024).min(img.len());
        let u = Upload {
            image: 0,
            off: off as u32,
            data: &img[off..end],
            len: (off == 0).then_some(img.len() as u32),
            sha: (off == 0).then_some(image_digest(&img)),
            upgrade: false,
        };
        // Paced as over a slow link (the whole upload takes about a second), so that
        // steps fall between the chunks.
        std::thread::sleep(Duration::from_millis(2));
        let a = client.send(Request::Upload(u)).unwrap();
        match Response::decode(&a).unwrap().1 {
            Response::Upload { off: next, .. } => off = next as usize,
            other => panic!("upload refused: {other:?}"),
        }
    }
    let s1 = client.steps();
    let took = start.elapsed();
    // A step per period during the upload (at least half of them: the clock's reads and
    // the client's round trips are not exact).
    let periods = took.as_micros() as u64 / CONTROL_PERIOD_US;
    assert!(periods >= 5, "the upload took {took:?}");
    assert!(s1 - s0 >= periods / 2, "{} steps in {took:?}", s1 - s0);
    let hash = image_hash(&img);
    let states = client
        .send(Request::StateWrite {
            hash: Some(hash),
            confirm: false,
        })
        .unwrap();
    assert!(matches!(
        Response::decode(&states).unwrap().1,
        Response::States(_)
    ));
    client.send(Request::Reset).unwrap();
    let report = vehicle.join().unwrap().unwrap();
    // The figure BENCHMARKS.md quotes (`--nocapture` shows it).
    std::eprintln!(
        "{} bytes uploaded in {took:?}; {}",
        img.len(),
        report.text()
    );
    assert_eq!(report.sequence, Some(3));
    assert_eq!(report.resets, 1);
    assert_eq!(report.overruns, 0, "{}", report.text());
    assert!(report.worst.step_us <= CONTROL_PERIOD_US);
    assert!(u64::from(report.drive.steps()) > s1);
}

/// Finding (issue 25 §1): every upload start erases up to 112 sectors, and 100 starts in
/// 0.11 s wrote 45.9 MB. Starts draw from an erase budget: two of the largest image at
/// once, then one every 10 s; a reset does not refill it; small images cost little.
#[test]
fn upload_starts_are_rate_limited_by_the_sectors_they_erase() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[]), &mut buf);
    let mut host = Host::new();
    host.chunk = 1024;
    let big = largest_image(1);
    let begin = |host: &mut Host, fw: &mut Firmware<SimFlash<4>>, buf: &mut [u8]| {
        let u = Upload {
            image: 0,
            off: 0,
            data: &big[..1024],
            len: Some(big.len() as u32),
            sha: Some(image_digest(&big)),
            upgrade: false,
        };
        host.send(fw, Request::Upload(u), buf)
    };
    assert_eq!(begin(&mut host, &mut fw, &mut buf), Got::Off(1024));
    // A reset drops the upload, so the same start erases again.
    assert_eq!(host.send(&mut fw, Request::Reset, &mut buf), Got::Ok);
    assert_eq!(begin(&mut host, &mut fw, &mut buf), Got::Off(1024));
    assert_eq!(host.send(&mut fw, Request::Reset, &mut buf), Got::Ok);
    let erased = fw.erases().iter().map(|&n| u64::from(n)).sum::<u64>();
    match begin(&mut host, &mut fw, &mut buf) {
        Got::Err(rc::EBUSY, rsn) => assert!(rsn.contains("rate-limited"), "{rsn}"),
        other => panic!("a third start at once was not refused: {other:?}"),
    }
    // Refused before any erase.
    assert_eq!(
        fw.erases().iter().map(|&n| u64::from(n)).sum::<u64>(),
        erased
    );
    // Ten seconds later one more start of the largest image is paid for, and it installs.
    host.clock.now += crate::wear::REFILL_US;
    assert!(matches!(
        host.update(&mut fw, &big, &mut buf),
        Outcome::Booted(Boot::Image { sequence: 1, .. })
    ));
    // Small images cost two sectors a start.
    host.clock.now += crate::wear::REFILL_US;
    assert!(matches!(
        host.update(&mut fw, &image(Style::MN, 2), &mut buf),
        Outcome::Booted(Boot::Image { sequence: 2, .. })
    ));
}

/// A log shared with the test while the vehicle writes it.
#[derive(Clone, Default)]
struct SharedLog(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

impl std::io::Write for SharedLog {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Finding (issue 25 §1): a serial client that writes but never reads stalled the loop
/// (each answer waited up to a second for it). While one floods the pty with echo
/// requests and never reads, the car keeps its period and a UDP client is answered.
#[test]
fn a_serial_client_that_writes_but_never_reads_stalls_nobody() {
    use std::io::Write as _;
    let dir = tempfile::tempdir().unwrap();
    let addr: SocketAddr = "127.0.25.2:1337".parse().unwrap();
    let config = vehicle(dir.path(), addr, true);
    let log = SharedLog::default();
    let mut vehicle_log = log.clone();
    let vehicle = std::thread::spawn(move || run(&config, &mut vehicle_log));
    let path = loop {
        let text = String::from_utf8_lossy(&log.0.lock().unwrap()).to_string();
        if let Some(p) = text
            .lines()
            .find_map(|l| l.strip_prefix("hwirl-fw: SMP serial on "))
        {
            break p.to_string();
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let flood = std::thread::spawn(move || {
        let mut port = std::fs::OpenOptions::new().write(true).open(path).unwrap();
        let text = "x".repeat(1_000);
        let mut packet = [0u8; BUF_SIZE];
        let n = Request::Echo { d: &text }.encode(1, &mut packet).unwrap();
        let until = Instant::now() + Duration::from_millis(1_500);
        while Instant::now() < until {
            let _ = hwirl_core::wire::serial::encode_frame(&packet[..n], &mut |line| {
                port.write_all(line)
            });
        }
        port
    });
    let mut client = Udp::to(addr);
    let start = Instant::now();
    let mut slowest = Duration::ZERO;
    while start.elapsed() < Duration::from_millis(1_500) {
        let t = Instant::now();
        client.steps();
        slowest = slowest.max(t.elapsed());
    }
    let port = flood.join().unwrap();
    client.send(Request::Reset).unwrap();
    let report = vehicle.join().unwrap().unwrap();
    drop(port);
    assert_eq!(report.overruns, 0, "{}", report.text());
    assert!(slowest < Duration::from_millis(250), "{slowest:?}");
}

/// The transfer experiment's dense traffic: p x 2, v x 1.3 of the default.
fn dense() -> hwirl_core::highway::TrafficModel {
    hwirl_core::highway::TrafficModel::new(
        [(0.4, 0.39), (0.6, 0.65), (0.8, 0.91)]
            .map(|(arrival, closing)| hwirl_core::highway::LaneTraffic { arrival, closing }),
    )
    .unwrap()
}

/// `hwirl-fw run --replan` in dense traffic with an image that carries a reward (trained,
/// as its missing training traffic says, in the default traffic), `budget` backups per
/// control period: the estimate leaves the band, a plan runs in the background slice and
/// finishes (the `replan` statistics and the log say so), no step overruns its period
/// while it runs, and a reset starts from the image's table again. Returns the run's
/// report and the seconds from the start to the first finished plan.
fn replan_while_driving(addr: &str, budget: u32) -> (crate::sim::main_loop::RunReport, f64) {
    use hwirl_core::wire::smp::stats::REPLAN;
    let dir = tempfile::tempdir().unwrap();
    let mut reward = std::vec![0u8; MAX_IMAGE_LEN];
    let n = hwirl_core::image::write_example_reward_image(&mut reward).unwrap();
    reward.truncate(n);
    std::fs::write(dir.path().join("flash.bin"), flashed::<4>(0xff, &[reward])).unwrap();
    let addr: SocketAddr = addr.parse().unwrap();
    let mut config = vehicle(dir.path(), addr, false);
    config.traffic = dense();
    config.replan = Some(crate::replan::ReplanConfig {
        budget,
        ..Default::default()
    });
    let log = SharedLog::default();
    let mut vehicle_log = log.clone();
    let vehicle = std::thread::spawn(move || run(&config, &mut vehicle_log));
    let mut client = Udp::to(addr);
    let start = Instant::now();
    let before = client.group(REPLAN);
    assert_eq!(field(&before, "replans"), 0);
    // The estimate is there from the first step on (the prior, then the counts).
    assert!(before.iter().any(|f| f.0 == "v3_ppm"), "{before:?}");
    let plan = loop {
        let g = client.group(REPLAN);
        if field(&g, "replans") >= 1 {
            break g;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no plan: {g:?}");
        std::thread::sleep(Duration::from_millis(100));
    };
    let took = start.elapsed().as_secs_f64();
    assert!(field(&plan, "plans_started") >= 1);
    assert!(field(&plan, "last_sweeps") > 0, "{plan:?}");
    // Dense traffic: some lane's estimate moved away from the default's (v3 0.7, p3 0.4).
    assert!(
        field(&plan, "v3_ppm") > 750_000 || field(&plan, "p3_ppm") > 450_000,
        "{plan:?}"
    );
    let text = String::from_utf8_lossy(&log.0.lock().unwrap()).to_string();
    assert!(
        text.contains("re-planning on board") && text.contains("hwirl-fw: re-planned for traffic"),
        "{text}"
    );
    // A reset: the image's table drives again, no plan is counted (read after a few
    // steps of the new boot have reported).
    client.send(Request::Reset).unwrap();
    let steps = client.steps();
    std::thread::sleep(Duration::from_millis(300));
    assert!(client.steps() > steps);
    let after = client.group(REPLAN);
    assert_eq!(field(&after, "replans"), 0, "{after:?}");
    assert_eq!(field(&after, "planning"), 0, "{after:?}");
    let report = vehicle.join().unwrap().unwrap();
    assert_eq!(report.resets, 1);
    assert_eq!(report.replan.map(|r| r.replans), Some(0));
    assert_eq!(report.overruns, 0, "{}", report.text());
    assert!(report.worst.step_us <= CONTROL_PERIOD_US);
    // `run --json`: the drive's record, the timing and re-planning since the last boot
    // (the reset: no plan yet), with drive --json's fields.
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["steps"], u64::from(report.drive.steps()), "{json}");
    assert_eq!(
        json["collisions"],
        u64::from(report.drive.collisions()),
        "{json}"
    );
    assert_eq!(json["worst_step_us"], report.worst.step_us, "{json}");
    assert_eq!(json["overruns"], 0, "{json}");
    assert_eq!(json["resets"], 1, "{json}");
    let replan = &json["replan"];
    assert_eq!(replan["replans"], 0, "{json}");
    assert!(replan["table_agreement"].is_null(), "{json}");
    assert!(replan["estimate_ppm"][2][1].as_u64().is_some(), "{json}");
    assert!(replan["first_plan_sweeps"].is_null(), "{json}");
    (report, took)
}

/// Issue 26 §2 in the main loop of the drive-while-managed mode, with 20 sweeps of budget
/// per period (so the test is quick: the plan finishes in about a second of driving once
/// the estimate leaves the band).
#[test]
fn the_car_replans_in_the_background_slice_within_its_period_and_a_reset_starts_from_the_table() {
    let (report, took) = replan_while_driving("127.0.25.3:1337", 20_000);
    // The figure BENCHMARKS.md quotes (`--nocapture` shows it).
    std::eprintln!("first plan after {took:.1} s; {}", report.text());
}

/// The same with the default budget (one sweep a period: the plan takes its sweeps'
/// count of periods): `cargo test -p hwirl-fw --lib -- --ignored --nocapture
/// replans_with_the_default_budget` (about 40 s).
#[test]
#[ignore = "a measurement: about 40 s of driving"]
fn replans_with_the_default_budget() {
    let (report, took) = replan_while_driving("127.0.25.4:1337", crate::replan::DEFAULT_BUDGET);
    std::eprintln!("first plan after {took:.1} s; {}", report.text());
}
