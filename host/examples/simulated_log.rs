//! Write a vehicle log of hwirl's own simulator (README "Vehicle logs"): `TRACKS` drives of
//! `ROWS` steps by the MB style in `FAR_TRAFFIC` (not the default traffic), gaps at the
//! midpoints of 10 m cells, for `hwirl import-log` and `hwirl fit-traffic` to read back.
//!
//! ```sh
//! cargo run --release -p hwirl --example simulated_log -- 1000 1000 log.csv   # a million rows
//! ```

use std::io::Write;
use std::process::ExitCode;

use hwirl::vehicle_log::simulate::{SimulatedLogConfig, write_simulated_log};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(tracks), Some(rows), Some(out)) = (
        args.first().and_then(|a| a.parse().ok()),
        args.get(1).and_then(|a| a.parse().ok()),
        args.get(2),
    ) else {
        eprintln!("usage: simulated_log TRACKS ROWS OUT.csv (e.g. 1000 1000 log.csv)");
        return ExitCode::from(2);
    };
    let config = SimulatedLogConfig::far_traffic(tracks, rows, 1);
    let result = std::fs::File::create(out).and_then(|f| {
        let mut w = std::io::BufWriter::new(f);
        write_simulated_log(&config, &mut w, &|| {})?;
        w.flush()
    });
    match result {
        Ok(()) => {
            println!("wrote {out}: {} rows", tracks * rows);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("cannot write {out}: {e}");
            ExitCode::FAILURE
        }
    }
}
