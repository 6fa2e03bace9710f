//! hwirl's traffic model fitted to a vehicle log (`hwirl fit-traffic`).

use crate::report::traffic::{FitSource, fit_text, write_fit};
use crate::vehicle_log::fit::{TrafficFit, TransitionCounts};

use super::import_log::{GridArgs, read_with_progress};
use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct FitTrafficArgs {
    /// The vehicle log (the format `import-log` reads).
    #[arg(value_name = "LOG.csv")]
    log: PathBuf,
    /// The configuration file to write (`[traffic] p = [...] v = [...]`, for `--config`);
    /// `STEM-fit.csv` and `STEM-fit.svg` (the goodness of fit) are written beside it.
    #[arg(long, value_name = "FILE.toml")]
    out: PathBuf,
    #[command(flatten)]
    grid: GridArgs,
}

/// Run the command.
pub(crate) fn run(args: FitTrafficArgs, out: &mut dyn Write) -> Result<()> {
    let grid = args.grid.grid()?;
    let log = read_with_progress(&args.log)?;
    let mut counts = TransitionCounts::default();
    for states in crate::vehicle_log::quantize(&log, grid) {
        counts.add_episode(&states);
    }
    let fit = TrafficFit::from_counts(counts);
    let source = FitSource {
        log: &args.log,
        rows: log.rows.len(),
        cell_m: grid.cell_m(),
        range_m: grid.range_m(),
    };
    let name = args
        .out
        .file_name()
        .context("--out: expected a file name (e.g. traffic.toml)")?
        .to_owned();
    let dir = match args.out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    write!(out, "{}", fit_text(&fit))?;
    // Written as a set: the configuration and its goodness-of-fit files, or none.
    let set = crate::io::output_set::OutputSet::begin(&dir, &[&args.log])?;
    write_fit(&fit, &source, &set.dir().join(&name))
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    set.commit(&[&name.to_string_lossy()])?;
    writeln!(
        out,
        "wrote {} ([traffic] p, v; use it with --config) and its goodness of fit beside it",
        args.out.display()
    )?;
    Ok(())
}
