//! Vehicle logs into demonstrations (`hwirl import-log`).

use hwirl_core::gap::GapGrid;

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct ImportLogArgs {
    /// The vehicle log (CSV: `track,t,lane,speed,gap1,rel1,gap2,rel2,gap3,rel3[,driver]`;
    /// README "Vehicle logs").
    #[arg(value_name = "LOG.csv")]
    log: PathBuf,
    /// Output folder: demonstrations.csv, tracks.csv, episodes.csv (with a `driver`
    /// column), import.json.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    grid: GridArgs,
}

/// The quantizer's cell length and range (`--cell`, `--range`), shared with `fit-traffic`.
#[derive(Debug, Args)]
pub(crate) struct GridArgs {
    /// Cell length in metres: a gap in (0, M) is distance 1, [M, 2M) distance 2, ...
    #[arg(long, value_name = "M", default_value_t = GapGrid::DEFAULT.cell_m())]
    cell: f32,
    /// Range in metres: a gap at or beyond it (or none) is distance 9, no car in sight.
    #[arg(long, value_name = "M", default_value_t = GapGrid::DEFAULT.range_m())]
    range: f32,
}

impl GridArgs {
    /// The checked grid.
    pub(crate) fn grid(&self) -> Result<GapGrid> {
        GapGrid::new(self.cell, self.range).map_err(|e| anyhow::anyhow!("--cell/--range: {e}"))
    }
}

/// Read `log` with a progress bar (rows checked).
pub(crate) fn read_with_progress(log: &std::path::Path) -> Result<crate::vehicle_log::VehicleLog> {
    let bar = progress_bar(0, "rows checked");
    let log = crate::vehicle_log::read_log(log, &|done, total| {
        bar.set_length(total);
        bar.set_position(done);
    })?;
    bar.finish_and_clear();
    Ok(log)
}

/// Run the command.
pub(crate) fn run(args: ImportLogArgs, out: &mut dyn Write) -> Result<()> {
    let grid = args.grid.grid()?;
    let log = read_with_progress(&args.log)?;
    let imported = crate::vehicle_log::import(&log, grid);
    let r = &imported.report;
    if r.episodes == 0 {
        bail!(
            "{}: no track has two rows one recording step apart, so there is no demonstration step",
            args.log.display()
        );
    }
    let set = crate::io::output_set::OutputSet::begin(&args.out, &[&args.log])?;
    crate::vehicle_log::write_imported(&imported, set.dir())
        .with_context(|| format!("cannot write into {}", args.out.display()))?;
    set.commit(&["import.json"])?;
    writeln!(
        out,
        "{} rows, {} tracks, step {} s -> {} episodes ({} steps; {} one-row episodes give none), cells of {} m, range {} m",
        r.rows,
        r.tracks,
        r.step_s
            .map_or_else(|| "?".into(), crate::vehicle_log::step_text),
        r.episodes,
        r.steps,
        r.single_row_episodes,
        r.cell_m,
        r.range_m
    )?;
    writeln!(
        out,
        "wrote {}: demonstrations.csv, tracks.csv{}, import.json",
        args.out.display(),
        if imported.styles.is_some() {
            ", episodes.csv"
        } else {
            ""
        }
    )?;
    Ok(())
}
