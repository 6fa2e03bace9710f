//! Write the image format's largest image (`hwirl_core::image::MAX_IMAGE_LEN` bytes: the
//! policy with its training traffic, a dense projection of d = 16 with importance rating,
//! and the reward section with its discount and form), signed with a PEM key, for measuring the worst case of an
//! upload (BENCHMARKS.md, "Upload time"). No training makes one: the highway's learned
//! projections are sparse (`hwirl export --set pca.variance_share=1` stores 16 features
//! in 152,696 bytes), so this fills every pair's codes with a fixed non-zero pattern.
//!
//! ```sh
//! cargo run --release -p hwirl --example largest_image -- keys/hwirl.key 5 largest.hwi
//! ```

use std::process::ExitCode;

use hwirl::core::highway::TrafficModel;
use hwirl::core::image::{
    Codes, ImageBuilder, ImageVersion, MAX_IMAGE_LEN, QuantizedProjection, QuantizedReward,
};
use hwirl::core::projection::{RewardForm, RewardOrigin};
use hwirl::core::style::Style;
use hwirl::core::table::PackedPolicy;

/// Pairs of the highway MDP (states x actions).
const PAIRS: usize = hwirl::core::highway::STATES * hwirl::core::highway::ACTIONS;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(key), Some(seq), Some(out)) = (
        args.first(),
        args.get(1).and_then(|a| a.parse::<u32>().ok()),
        args.get(2),
    ) else {
        eprintln!("usage: largest_image KEY.pem SEQ OUT.hwi (e.g. keys/hwirl.key 5 largest.hwi)");
        return ExitCode::from(2);
    };
    let key = match hwirl::image::read_signing_key(std::path::Path::new(key)) {
        Ok(key) => key,
        Err(e) => {
            eprintln!("largest_image: {e}");
            return ExitCode::FAILURE;
        }
    };
    // Codes -3..=3, never 0 for every feature of a pair: the dense encoding is smaller.
    let codes: Vec<i8> = (0..PAIRS * 16)
        .map(|i| (i % 6) as i8 - 3 + i8::from(i % 6 >= 3))
        .collect();
    let unit = [0.5f32; 16];
    let reward = vec![-3i16; PAIRS];
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let built = ImageBuilder::new(&PackedPolicy::from_policy(&Style::LM3))
        .style("LM3-largest")
        .sequence(seq)
        .version(ImageVersion::new(0, 0, 0, seq))
        .traffic(TrafficModel::DEFAULT)
        .projection(QuantizedProjection {
            gamma: 0.999,
            scales: &unit,
            mu_e: &unit,
            centre: &unit,
            w: &unit,
            sqrt_ev: Some(&unit),
            codes: Codes::Dense(&codes),
        })
        .reward(QuantizedReward {
            scale: 0.5,
            values: &reward,
        })
        .reward_origin(RewardOrigin {
            discount: 0.999,
            form: RewardForm::Linear,
        })
        .write_signed(&mut buf, &key);
    let n = match built {
        Ok(n) => n,
        Err(e) => {
            eprintln!("largest_image: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Err(e) = std::fs::write(out, &buf[..n]) {
        eprintln!("largest_image: {out}: {e}");
        return ExitCode::FAILURE;
    }
    println!("wrote {out}: {n} bytes (MAX_IMAGE_LEN {MAX_IMAGE_LEN}), sequence {seq}");
    ExitCode::SUCCESS
}
