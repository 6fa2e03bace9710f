//! The instructions of one control period with re-planning on, for callgrind
//! (BENCHMARKS.md, "the worst control step with a slice running"):
//!
//! ```sh
//! cargo build --release -p hwirl-fw --example step_cost
//! valgrind --tool=callgrind --toggle-collect='step_cost::control_period' \
//!     --dump-after='step_cost::control_period' --callgrind-out-file=period.out \
//!     target/release/examples/step_cost 400
//! grep -h '^summary:' period.out.* # one dump per period, in order
//! ```
//!
//! `step_cost STEPS` drives the reward image of `write_example_reward_image` (the default
//! traffic is its prior) for STEPS control steps in dense traffic with the firmware's
//! default re-planning settings (1,000 backups a step): each period is one
//! `control_period` call, the step (`Controller::step_replanned`: the lookup, the
//! simulator, the estimate) and then its slice of the plan under way (`Replanner::slice`,
//! nothing while no plan runs). It prints, for every period, whether a plan was under
//! way during its slice and whether a plan finished in it, so each callgrind dump (one per
//! call, numbered from 1) is known to be a step alone or a step with a slice.

use hwirl_core::highway::{LaneTraffic, TrafficModel};
use hwirl_core::image::{
    MAX_IMAGE_LEN, ValidImage, example_public_key, write_example_reward_image,
};
use hwirl_core::planner::PlanBuffers;
use hwirl_fw::control::{Controller, Pilot};
use hwirl_fw::replan::{ReplanConfig, Replanner};

/// One control period: the step, then its slice. Returns whether a plan was under way
/// for the slice and whether one finished in it. Not inlined, so callgrind can count it.
#[inline(never)]
fn control_period(c: &mut Controller<'_>, r: &mut Replanner<'_, '_>) -> (bool, bool) {
    std::hint::black_box(c.step_replanned(r));
    let planning = r.planning();
    (planning, r.slice())
}

fn main() {
    let steps: u32 = match std::env::args().nth(1).map(|s| s.parse()) {
        Some(Ok(n)) => n,
        _ => {
            eprintln!("usage: step_cost STEPS");
            std::process::exit(2);
        }
    };
    let mut bytes = vec![0u8; MAX_IMAGE_LEN];
    let n = write_example_reward_image(&mut bytes).expect("the example image fits");
    let image = ValidImage::validate(&bytes[..n], &example_public_key()).expect("valid image");
    // The dense traffic of BENCHMARKS.md's re-planning tables.
    let dense = TrafficModel::new(
        [(0.4, 0.39), (0.6, 0.65), (0.8, 0.91)]
            .map(|(arrival, closing)| LaneTraffic { arrival, closing }),
    )
    .expect("valid traffic");
    let mut buffers = Box::new(PlanBuffers::new());
    let mut r = Replanner::new(&image, &mut buffers, ReplanConfig::default())
        .expect("default settings")
        .expect("the image has a reward");
    let mut c = Controller::new(Pilot::Image(image), dense, 7);
    let (mut idle, mut sliced) = (0u32, 0u32);
    for step in 1..=steps {
        let (planning, finished) = control_period(&mut c, &mut r);
        let kind = match (planning, finished) {
            (false, _) => {
                idle += 1;
                "step"
            }
            (true, false) => {
                sliced += 1;
                "step+slice"
            }
            (true, true) => {
                sliced += 1;
                "step+slice (plan finished)"
            }
        };
        println!("period {step}: {kind}");
    }
    let s = r.status();
    println!(
        "{steps} periods: {idle} without a plan under way, {sliced} with a slice; {} plans \
         finished (first started at step {:?}, switched after step {:?}, {} sweeps)",
        s.replans, s.first_start_step, s.first_switch_step, s.last_sweeps
    );
}
