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

use hwirl_core::highway::TrafficModel;
use hwirl_core::image::{
    MAX_IMAGE_LEN, ValidImage, example_public_key, write_example_image, write_example_reward_image,
};
use hwirl_core::planner::{PlanBuffers, PlanConfig, PlanReward, PlanStatus, Planner};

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
    let mut planner =
        Planner::new(&reward, 0.999, &TrafficModel::DEFAULT, config).expect("valid settings");
    let mut buffers = PlanBuffers::new();
    let report = loop {
        if let PlanStatus::Done(r) = planner
            .step(&reward, &mut buffers, 1000)
            .expect("the same reward")
        {
            break r;
        }
    };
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
}
