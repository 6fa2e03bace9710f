//! Plan once with the on-board planner, for instruction counts (BENCHMARKS.md):
//!
//! ```sh
//! cargo build --release -p hwirl-core --example plan
//! valgrind --tool=callgrind --toggle-collect='*Planner*step*' \
//!     target/release/examples/plan table 120
//! ```
//!
//! `plan KIND SWEEPS`: KIND `table` plans the reward section of
//! `write_example_reward_image` (pseudo-random int16 codes),
//! `projection` the projection of the example image of `core/IMAGE.md`; SWEEPS is the
//! sweep cap (the tolerance is 0, so a plan runs exactly that many sweeps unless the
//! arithmetic's floor stops it first, which the output says). Discount 0.999, the
//! default traffic, 1,000 backups per `step` call.

use hwirl_core::highway::{LaneTraffic, TrafficModel};
use hwirl_core::image::{
    MAX_IMAGE_LEN, ValidImage, example_public_key, write_example_image, write_example_reward_image,
};
use hwirl_core::planner::{PlanBuffers, PlanConfig, PlanReport, PlanReward, PlanStatus, Planner};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(kind), Some(sweeps)) = (args.get(1), args.get(2).and_then(|s| s.parse().ok())) else {
        eprintln!("usage: plan table|projection SWEEPS");
        std::process::exit(2);
    };
    let mut bytes = vec![0u8; MAX_IMAGE_LEN];
    let n = match kind.as_str() {
        "table" => write_example_reward_image(&mut bytes).expect("the image fits"),
        "projection" => write_example_image(&mut bytes).expect("the example image fits"),
        _ => {
            eprintln!("KIND is table or projection");
            std::process::exit(2);
        }
    };
    let image = ValidImage::validate(&bytes[..n], &example_public_key()).expect("valid image");
    let reward = PlanReward::of(&image).expect("the image has a reward");
    let config = PlanConfig::default()
        .with_tolerance(0.0)
        .with_max_sweeps(sweeps);
    let mut buffers = PlanBuffers::new();
    let report = plan(&reward, &TrafficModel::DEFAULT, config, &mut buffers);
    let floor = if report.at_floor() {
        " (at the floor)"
    } else {
        ""
    };
    println!(
        "{kind}: {} sweeps{floor}, value error {:.3e} (relative {:.3e}); RAM: buffers {} \
         bytes, planner {} bytes",
        report.sweeps(),
        report.value_error(),
        report.relative_error(),
        hwirl_core::planner::PLAN_BUFFERS_LEN,
        std::mem::size_of::<Planner>()
    );
    // Re-plan for other traffic with the default settings: warm from the values above,
    // and cold.
    let lanes = TrafficModel::DEFAULT.lanes();
    let shifted = [
        (
            "dense",
            lanes.map(|l| LaneTraffic {
                arrival: (l.arrival * 2.0).min(1.0),
                ..l
            }),
        ),
        (
            "sparse",
            lanes.map(|l| LaneTraffic {
                arrival: l.arrival / 4.0,
                ..l
            }),
        ),
        ("swapped", [lanes[2], lanes[1], lanes[0]]),
    ];
    for (name, lanes) in shifted {
        let model = TrafficModel::new(lanes).expect("valid traffic");
        let mut warm = buffers.clone();
        let w = plan(&reward, &model, PlanConfig::default(), &mut warm);
        let c = plan(
            &reward,
            &model,
            PlanConfig::default(),
            &mut PlanBuffers::new(),
        );
        println!(
            "  re-plan for {name} traffic: {} sweeps warm, {} cold",
            w.sweeps(),
            c.sweeps()
        );
    }
}

/// Plan to the end in calls of 1,000 backups.
fn plan(
    reward: &PlanReward<'_>,
    model: &TrafficModel,
    config: PlanConfig,
    buffers: &mut PlanBuffers,
) -> PlanReport {
    let mut planner = Planner::new(reward, 0.999, model, config).expect("valid settings");
    loop {
        if let PlanStatus::Done(r) = planner
            .step(reward, buffers, 1000)
            .expect("the same reward")
        {
            return r;
        }
    }
}
