//! Learning on an MDP folder (`hwirl irl`).

use hwirl::IrlFolderConfig;

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct IrlArgs {
    /// An MDP folder with features.csv.
    #[arg(long, value_name = "DIR")]
    mdp: PathBuf,
    /// Demonstrations: `episode,t,state,action`.
    #[arg(long, value_name = "FILE.csv")]
    demos: PathBuf,
    /// `--config`, `--set`, `--gamma`: the discount and the learners' settings (`learn.*`)
    /// apply.
    #[command(flatten)]
    settings: super::settings::SettingsArgs,
    /// The learner (`hwirl learners` lists them; `--algorithm` is the old name of this
    /// flag).
    #[arg(long, alias = "algorithm", value_name = "NAME", default_value = "projection", value_parser = parse_learner)]
    learner: LearnerRef,
    /// Seed of the random initial policy.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: IrlArgs, out: &mut dyn Write) -> Result<()> {
    let settings = args.settings.load([])?;
    let config = IrlFolderConfig {
        learner: args.learner,
        gamma: settings.gamma,
        learn: settings.learn,
        seed: args.seed,
    };
    let report = hwirl::irl_folder(&args.mdp, &args.demos, &config, &args.out)?;
    hwirl::write_config(&args.out, &settings)?;
    let t = report
        .final_t
        .map_or_else(String::new, |t| format!(", final t = {t:.3e}"));
    writeln!(
        out,
        "{}: {} iterations{}{t}, output policy from iteration {}; wrote {}",
        args.learner.name(),
        report.iterations,
        if report.converged {
            ""
        } else {
            " (stopped at its cap, not converged)"
        },
        report.best_iteration,
        args.out.display()
    )?;
    Ok(())
}
