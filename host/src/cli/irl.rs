//! Learning on an MDP folder (`hwirl irl`).

use crate::experiment::{FolderFeatures, IrlFolderConfig, IrlFolderInput};

use super::prelude::*;
use super::settings::flag;

/// The keys of a configuration that apply to `hwirl irl` (the rest are the highway
/// experiment's), the keys its config.toml holds.
const IRL_KEYS: &[&str] = &["seed", "gamma", "learner", "pca", "learn"];

#[derive(Debug, Args)]
pub(crate) struct IrlArgs {
    /// An MDP folder (transitions.csv, start.csv; features.csv for --features folder).
    #[arg(long, value_name = "DIR")]
    mdp: PathBuf,
    /// The expert's demonstrations: `episode,t,state,action`. Repeat it to pool the
    /// episodes of several files.
    #[arg(long, value_name = "FILE.csv", action = ArgAction::Append, required = true)]
    demos: Vec<PathBuf>,
    /// The features the reward is linear in: `folder` (the folder's features.csv) or
    /// `pca` (the paper's abstract features: the zeta of every episode of the --basis
    /// files on this MDP, their PCA keeping the configuration's share of the eigenvalue
    /// sum, 99.9% by default, as `reproduce` does on the highway).
    #[arg(long, value_name = "folder|pca", default_value_t = FolderFeatures::Folder)]
    features: FolderFeatures,
    /// With --features pca: the demonstrations whose episodes make the PCA basis, one
    /// sample per episode (default: the --demos files). Repeatable.
    #[arg(long, value_name = "BASIS.csv", action = ArgAction::Append)]
    basis: Vec<PathBuf>,
    /// With --features pca: scale each abstract feature by the square root of its
    /// eigenvalue (the paper's importance rating, its "modified" algorithm).
    #[arg(long)]
    importance: bool,
    /// `--config`, `--set`, `--gamma`: the seed, the discount, the learner, the PCA share
    /// (`pca.*`) and the learners' settings (`learn.*`) apply; config.toml records exactly
    /// those, and `--config` of it runs the same again.
    #[command(flatten)]
    settings: super::settings::SettingsArgs,
    /// The learner (`hwirl learners` lists them; `--algorithm` is the old name of this
    /// flag): the same as `--set learner=NAME` (default projection).
    #[arg(long, alias = "algorithm", value_name = "NAME", value_parser = parse_learner)]
    learner: Option<LearnerRef>,
    /// Seed of the learner's random choices (the projection method's initial policy):
    /// the same as `--set seed=N` (default 1).
    #[arg(long)]
    seed: Option<u64>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: IrlArgs, out: &mut dyn Write) -> Result<()> {
    let settings = args.settings.load([
        flag("--seed", "seed", args.seed),
        flag("--learner", "learner", args.learner.map(LearnerRef::name)),
    ])?;
    let config = IrlFolderConfig {
        learner: settings.learner,
        gamma: settings.gamma,
        learn: settings.learn.clone(),
        seed: settings.seed,
        features: args.features,
        importance: args.importance,
        pca: settings.pca,
    };
    let inputs = IrlFolderInput {
        mdp: args.mdp,
        demos: args.demos,
        basis: args.basis,
    };
    let report = crate::experiment::irl_folder(&inputs, &config, &args.out)?;
    crate::config::write_config_keys(&args.out, &settings, IRL_KEYS)?;
    let t = report
        .final_t
        .map_or_else(String::new, |t| format!(", final t = {t:.3e}"));
    let f = &report.features;
    let features = match f.basis_episodes {
        Some(n) => format!(
            "d = {} abstract features (PCA of {n} basis episodes, {} importance rating)",
            f.k,
            if f.importance { "with" } else { "without" }
        ),
        None => format!("{} folder features", f.k),
    };
    let capped = match report.capped {
        0 => String::new(),
        n => format!(
            " ({n} CAPPED: a best response stopped at {} sweeps or an occupancy at {} steps before its tolerance)",
            crate::learn::BEST_RESPONSE_MAX_SWEEPS,
            crate::learn::OCCUPANCY_MAX_STEPS
        ),
    };
    writeln!(
        out,
        "{} on {features}: {} iterations{}{capped}{t}, output policy from iteration {}; wrote {}",
        settings.learner.name(),
        report.iterations,
        if report.converged {
            String::new()
        } else {
            crate::solve::not_converged_note("iteration cap")
        },
        report.best_iteration,
        args.out.display()
    )?;
    Ok(())
}
