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
    /// `--config`, `--set`: the traffic model and the demonstration's steps and noise apply.
    #[command(flatten)]
    settings: super::settings::SettingsArgs,
}

/// Run the command.
pub(crate) fn run(args: ExportMdpArgs, out: &mut dyn Write) -> Result<()> {
    let settings = args.settings.load([])?;
    hwirl::write_highway(&args.out, &settings.traffic)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    if let Some(style) = args.demo_style {
        let run = drive(
            &style,
            &DriveConfig {
                seed: args.seed,
                steps: settings.demo_steps,
                noise: settings.demo_noise,
                traffic: settings.traffic,
            },
        );
        let episode: Vec<(usize, usize)> = run
            .trajectory
            .iter()
            .map(|s| (usize::from(s.state.index()), usize::from(s.action.index())))
            .collect();
        let path = args.out.join("demonstrations.csv");
        hwirl::write_demonstrations(&path, &[episode])
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    hwirl::write_config(&args.out, &settings)?;
    writeln!(
        out,
        "wrote {}: transitions.csv, start.csv, features.csv, config.toml{}",
        args.out.display(),
        if args.demo_style.is_some() {
            ", demonstrations.csv"
        } else {
            ""
        }
    )?;
    Ok(())
}
