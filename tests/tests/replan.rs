//! On-board re-planning end to end through the binaries (issue 26 §4): `hwirl export
//! --train-style MN --with-reward` (trained in the default traffic), flashed with `hwirl
//! flash` into `hwirl-fw serve`, driven by `hwirl-fw drive --replan --json` in the
//! transfer experiment's dense traffic, and planned on the host by `hwirl replan`.
//!
//! - The vehicle re-plans within [`SWITCH_WITHIN_STEPS`] steps of driving, and its
//!   agreement with MN's rule over the steps its plans drove is above the agreement over
//!   the steps the image's table drove, and within 1 point of the host's re-planned reward
//!   (ii) driven over the same drive: `hwirl replan --traffic dense` (the fixed-point
//!   planner, as `hwirl transfer`'s (ii) fixed-point row) and `hwirl_core`'s simulator
//!   with the same seed and length (the agreement over a drive is what the vehicle
//!   measures, so the host's figure is measured the same way).
//! - The policy the vehicle switched to first is the one `hwirl replan --traffic` writes
//!   for the traffic the vehicle planned it for (the same SHA-256 of the packed policy,
//!   and the same table read back from `hwirl replan`'s CSV).
//!
//! `cargo test -p hwirl-tests --test replan -- --ignored --nocapture` prints the table of
//! BENCHMARKS.md: steps and sweeps to re-plan after each traffic shift of `hwirl
//! transfer`'s table.
//!
//! The binaries come from the build folder (`cargo build -p hwirl -p hwirl-fw`; `cargo
//! test --workspace` builds them), or `HWIRL_BIN_DIR`.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use hwirl::core::highway::State;
use hwirl::core::style::{Policy, Style};
use hwirl::demo::{DriveConfig, drive as host_drive};
use hwirl::experiment::ExperimentConfig;
use hwirl::experiment::transfer::Target;
use hwirl::policy::TabularPolicy;

mod common;
use common::bin;

/// Steps of the drive (10 minutes at 10 Hz) and its traffic seed.
const TICKS: u32 = 6_000;
const SEED: u64 = 7;

/// The first plan drives within this many steps of the drive's start (60 simulated
/// seconds): the estimate leaves the band after about 10 s of dense traffic, and a plan of
/// about 230 sweeps at one sweep a step takes about 23 s.
const SWITCH_WITHIN_STEPS: u32 = 600;

/// Run `program` with `args` in `dir`; its standard output (panics on a failure).
fn run(dir: &Path, program: &str, args: &[&str]) -> String {
    let out = Command::new(bin(program))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{program} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A key pair and MN trained with its reward in the default traffic, flashed over UDP on
/// `addr` (each test its own loopback address) into `dir/flash.bin`.
fn flashed_mn(dir: &Path, addr: &str) -> PathBuf {
    run(dir, "hwirl", &["keygen", "--out", "keys"]);
    run(
        dir,
        "hwirl",
        &[
            "export",
            "--train-style",
            "MN",
            "--with-reward",
            "--key",
            "keys/hwirl.key",
            "--seq",
            "1",
            "--out",
            "mn.hwi",
        ],
    );
    let mut serve = Command::new(bin("hwirl-fw"))
        .args([
            "serve",
            "--flash",
            "flash.bin",
            "--udp",
            addr,
            "--pubkey",
            "keys/hwirl.pub",
            "--resets",
            "1",
        ])
        .current_dir(dir)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(serve.stdout.take().unwrap()).lines();
    assert!(
        lines.any(|l| l.unwrap().contains("SMP over UDP")),
        "the firmware did not start"
    );
    run(dir, "hwirl", &["flash", "mn.hwi", "--udp", addr]);
    // The rest of its log, then its end (after the reset `hwirl flash` asked for).
    lines.for_each(drop);
    assert!(serve.wait().unwrap().success());
    dir.join("mn.hwi")
}

/// `p1,p2,p3,v1,v2,v3` of `hwirl_core::highway::TrafficModel` as the binaries read it
/// (`f64`'s shortest round-trip form: the numbers parse back exactly).
fn traffic_arg(lanes: &[[f64; 2]; 3]) -> String {
    let p = lanes.iter().map(|l| l[0].to_string());
    let v = lanes.iter().map(|l| l[1].to_string());
    p.chain(v).collect::<Vec<_>>().join(",")
}

/// `hwirl-fw drive --replan --json` in `traffic` on the flash in `dir`.
fn drive_replanning(dir: &Path, traffic: &str) -> serde_json::Value {
    let ticks = TICKS.to_string();
    let seed = SEED.to_string();
    let out = run(
        dir,
        "hwirl-fw",
        &[
            "drive",
            "--flash",
            "flash.bin",
            "--pubkey",
            "keys/hwirl.pub",
            "--ticks",
            &ticks,
            "--seed",
            &seed,
            "--traffic",
            traffic,
            "--replan",
            "--json",
        ],
    );
    serde_json::from_str(&out).unwrap()
}

fn dense() -> [[f64; 2]; 3] {
    let t = Target::Dense.traffic(&ExperimentConfig::default());
    t.lanes().map(|l| [l.arrival, l.closing])
}

/// Agreement of `policy` with MN's rule over a host drive in `traffic` (the vehicle's seed
/// and length).
fn host_agreement(policy: &TabularPolicy, traffic: hwirl::core::highway::TrafficModel) -> f64 {
    let d = host_drive(policy, &DriveConfig::new(TICKS, SEED).with_traffic(traffic));
    let agree = d
        .trajectory
        .iter()
        .filter(|s| Style::MN.action(s.state) == s.action)
        .count();
    agree as f64 / d.trajectory.len() as f64
}

#[test]
fn in_dense_traffic_the_vehicle_replans_and_its_agreement_rises_to_the_hosts_replanned_reward() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    flashed_mn(dir, "127.0.26.1:1337");
    let dense_arg = traffic_arg(&dense());
    let t = drive_replanning(dir, &dense_arg);
    let r = &t["replan"];
    let switched = r["first_switch_step"]
        .as_u64()
        .expect("the vehicle re-planned");
    assert!(
        switched <= u64::from(SWITCH_WITHIN_STEPS),
        "the first plan drove from step {switched}: {r}"
    );
    let table = r["table_agreement"].as_f64().unwrap();
    let replanned = r["replanned_agreement"].as_f64().unwrap();
    // The host's (ii): the reward re-planned in dense traffic, driven the same way.
    run(
        dir,
        "hwirl",
        &[
            "replan",
            "--image",
            "mn.hwi",
            "--pubkey",
            "keys/hwirl.pub",
            "--traffic",
            &dense_arg,
            "--out",
            "mn-dense.csv",
        ],
    );
    let plan = TabularPolicy::read_csv(&dir.join("mn-dense.csv")).unwrap();
    let dense_model = Target::Dense.traffic(&ExperimentConfig::default());
    let host = host_agreement(&plan, dense_model);
    eprintln!(
        "first plan started at step {}, drove from step {switched} ({} sweeps last); agreement \
         with MN: table {table:.4}, re-planned {replanned:.4}, host's re-planned reward \
         {host:.4}",
        r["first_start_step"], r["last_sweeps"]
    );
    assert!(replanned > table, "table {table}, re-planned {replanned}");
    assert!(
        (replanned - host).abs() <= 0.01,
        "the vehicle's {replanned} against the host's {host}"
    );
}

#[test]
fn the_policy_hwirl_replan_writes_is_the_one_the_vehicle_switched_to() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    flashed_mn(dir, "127.0.26.2:1337");
    let t = drive_replanning(dir, &traffic_arg(&dense()));
    let r = &t["replan"];
    let planned: [[f64; 2]; 3] = serde_json::from_value(r["first_plan_traffic"].clone()).unwrap();
    let vehicle_sha = r["first_plan_sha256"].as_str().unwrap().to_string();
    let said = run(
        dir,
        "hwirl",
        &[
            "replan",
            "--image",
            "mn.hwi",
            "--pubkey",
            "keys/hwirl.pub",
            "--traffic",
            &traffic_arg(&planned),
            "--out",
            "first.csv",
        ],
    );
    assert!(
        said.contains(&format!("policy sha256 {vehicle_sha}")),
        "the vehicle's first plan {vehicle_sha}; hwirl replan: {said}"
    );
    // The table itself: the host's CSV packed as the image packs a policy has that hash.
    let host = TabularPolicy::read_csv(&dir.join("first.csv")).unwrap();
    let actions: Vec<_> = State::all().map(|s| host.action(s)).collect();
    let packed = hwirl::core::table::PackedPolicy::pack(&actions.try_into().unwrap());
    let sha: String = hwirl::core::image::sha256(packed.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(sha, vehicle_sha);
    // And it is not the image's table: the vehicle really switched.
    let image_table = hwirl::demo::read_image_policy(&dir.join("mn.hwi"), None)
        .unwrap()
        .policy;
    assert_ne!(image_table, host);
}

/// A reward-only image learned at a discount other than the default records it in its
/// reward section (encoding 1, `core/IMAGE.md`) with its form, and `hwirl replan` (the
/// vehicle's planner, `PlanReward::discount_of`) plans it at that discount: its plan is
/// the 0.99 plan of the reward, not the 0.999 (`DEFAULT_DISCOUNT`) one, which differs.
#[test]
fn a_reward_only_image_is_planned_at_the_discount_it_was_learned_with() {
    use hwirl::core::highway::TrafficModel;
    use hwirl::core::image::{EXAMPLE_SECRET_KEY, SigningKey, ValidImage};
    use hwirl::core::planner::{DEFAULT_DISCOUNT, PlanBuffers, PlanReward};
    use hwirl::core::projection::RewardForm;
    use hwirl::experiment::{Expert, ExportConfig, train};
    use hwirl::image::{plan_fixed, replan_image};

    let mut config = ExperimentConfig::default();
    config.gamma = 0.99;
    let trained = train(&config, &Expert::Style(Style::LN), true).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let request = ExportConfig {
        name: "LN",
        sequence: 1,
        version: Default::default(),
        with_projection: false,
        with_reward: true,
    };
    let exported = trained
        .export(&request, &key, &dir.path().join("ln.hwi"))
        .unwrap();
    let image = ValidImage::validate(&exported.bytes, &key.verifying_key()).unwrap();
    assert!(image.projection().is_none());
    let origin = image.reward().unwrap().origin().expect("encoding 1");
    assert_eq!((origin.discount, origin.form), (0.99, RewardForm::Linear));
    assert_eq!(PlanReward::discount_of(&image), 0.99);
    let replanned = replan_image(&exported.bytes, None, &TrafficModel::DEFAULT).unwrap();
    let reward = PlanReward::of(&image).unwrap();
    let plan_at = |gamma: f32| {
        plan_fixed(
            &reward,
            gamma,
            &TrafficModel::DEFAULT,
            &mut PlanBuffers::new(),
        )
        .unwrap()
        .policy
    };
    let learned = plan_at(0.99);
    let default = plan_at(DEFAULT_DISCOUNT);
    assert_ne!(learned, default, "the two discounts must plan differently");
    assert_eq!(replanned.policy, learned);
}

/// The traffic shifts of `hwirl transfer`'s table: steps to leave the band, steps until the
/// first plan drives, its sweeps, and plans in the drive (BENCHMARKS.md).
#[test]
#[ignore = "a measurement: prints the table of BENCHMARKS.md"]
fn steps_and_sweeps_to_replan_after_each_traffic_shift() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    flashed_mn(dir, "127.0.26.3:1337");
    let config = ExperimentConfig::default();
    println!(
        "| B | left the band (step) | first plan drove from (step) | simulated s to re-plan | \
         sweeps of the first plan | plans finished | agreement with MN, table / plans |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: | --- |");
    for target in [
        Target::Sparse,
        Target::Dense,
        Target::Swapped,
        Target::Faster,
    ] {
        let traffic = target
            .traffic(&config)
            .lanes()
            .map(|l| [l.arrival, l.closing]);
        let t = drive_replanning(dir, &traffic_arg(&traffic));
        let r = &t["replan"];
        let pct = |v: &serde_json::Value| {
            v.as_f64()
                .map_or("n/a".to_string(), |x| format!("{:.1}%", 100.0 * x))
        };
        let switched = r["first_switch_step"].as_u64();
        println!(
            "| {} | {} | {} | {} | {} | {} | {} / {} |",
            target.name(),
            r["first_start_step"],
            r["first_switch_step"],
            switched.map_or("n/a".to_string(), |s| format!("{:.1}", s as f64 / 10.0)),
            r["first_plan_sweeps"],
            r["replans"],
            pct(&r["table_agreement"]),
            pct(&r["replanned_agreement"])
        );
    }
}
