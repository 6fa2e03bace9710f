//! The highway as an MDP folder (`hwirl export-mdp`).

use hwirl::{DriveConfig, drive};

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct ExportMdpArgs {
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Also write `demonstrations.csv`: one 1200-step drive of this style (seeded).
    #[arg(long, value_parser = parse_style)]
    demo_style: Option<Style>,
    /// Seed of that demonstration's traffic.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// Run the command.
pub(crate) fn run(args: ExportMdpArgs, out: &mut dyn Write) -> Result<()> {
    // Written as a set: all files or none.
    let set = hwirl::OutputSet::begin(&args.out, &[])?;
    hwirl::write_highway(set.dir(), &TrafficModel::DEFAULT)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    if let Some(style) = args.demo_style {
        let run = drive(
            &style,
            &DriveConfig {
                seed: args.seed,
                ..DriveConfig::default()
            },
        );
        let episode: Vec<(usize, usize)> = run
            .trajectory
            .iter()
            .map(|s| (usize::from(s.state.index()), usize::from(s.action.index())))
            .collect();
        let path = args.out.join("demonstrations.csv");
        hwirl::write_demonstrations(&set.dir().join("demonstrations.csv"), &[episode])
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    set.commit(&[])?;
    writeln!(
        out,
        "wrote {}: transitions.csv, start.csv, features.csv{}",
        args.out.display(),
        if args.demo_style.is_some() {
            ", demonstrations.csv"
        } else {
            ""
        }
    )?;
    Ok(())
}
