//! Write the image format's largest image (`hwirl_core::image::MAX_IMAGE_LEN` bytes, as
//! `hwirl_core::image::write_largest_image` builds it: the policy with its training
//! traffic, a dense projection of d = 16 with importance rating, and the reward section
//! with its discount and form), signed with a PEM key, for measuring the worst case of an
//! upload (BENCHMARKS.md, "Upload time"). No training makes one: the highway's learned
//! projections are sparse (`hwirl export --set pca.variance_share=1` stores 16 features
//! in 152,704 bytes).
//!
//! ```sh
//! cargo run --release -p hwirl --example largest_image -- keys/hwirl.key 5 largest.hwi
//! ```

use std::process::ExitCode;

use hwirl::core::image::{LARGEST_IMAGE_CODES, MAX_IMAGE_LEN, write_largest_image};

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
    let mut codes = vec![0i8; LARGEST_IMAGE_CODES];
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let built = write_largest_image(&mut buf, &mut codes, &key, seq);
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
