//! The paper's experiment (`hwirl reproduce`).

use crate::report::table2::table_text;
use crate::report::{ReproduceConfig, reproduce};

use super::prelude::*;
use super::settings::{SettingsArgs, flag};

#[derive(Debug, Args)]
pub(crate) struct ReproduceArgs {
    #[command(flatten)]
    settings: SettingsArgs,
    /// First master seed (demonstrations, initial policies, evaluation drives); the same
    /// as `--set seed=N` (default 1).
    #[arg(long)]
    seed: Option<u64>,
    /// Number of seeds: seed, seed + 1, ... (means and standard deviations over them);
    /// the same as `--set seeds=K` (default 1).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=crate::io::MAX_SEEDS as u64))]
    seeds: Option<u64>,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// The learner (`hwirl learners` lists them; `--algorithm` is the old name of this
    /// flag); the same as `--set learner=NAME` (default projection).
    #[arg(long, alias = "algorithm", value_name = "NAME", value_parser = parse_learner)]
    learner: Option<LearnerRef>,
    /// Probability of a random action in the demonstrations (human imperfection); the
    /// same as `--set demo_noise=P` (default 0).
    #[arg(long, value_parser = parse_probability)]
    noise: Option<f64>,
    /// Do not draw the per-style time-space strips (`--set output.strips=false`).
    #[arg(long)]
    no_strips: bool,
    /// Do not export signed images of the learned policies (`--set output.images=false`).
    #[arg(long)]
    no_images: bool,
    /// Secret key that signs the images (default: OUT/keys/hwirl.key, generated if missing).
    #[arg(long, value_name = "KEY")]
    key: Option<PathBuf>,
}

/// Run the command.
pub(crate) fn run(args: ReproduceArgs, out: &mut dyn Write) -> Result<()> {
    let experiment = args.settings.load([
        flag("--seed", "seed", args.seed),
        flag("--seeds", "seeds", args.seeds),
        flag("--learner", "learner", args.learner.map(LearnerRef::name)),
        flag("--noise", "demo_noise", args.noise),
        flag(
            "--no-strips",
            "output.strips",
            args.no_strips.then_some(false),
        ),
        flag(
            "--no-images",
            "output.images",
            args.no_images.then_some(false),
        ),
    ])?;
    // Every output goes into a temporary folder beside --out and is moved in at the end,
    // report.json last; an existing OUT/keys/hwirl.key stays where it is and signs.
    let set = crate::io::output_set::OutputSet::begin(
        &args.out,
        &[args.key.as_deref()]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>(),
    )?;
    let existing_key = args.out.join("keys").join(crate::image::SECRET_KEY_FILE);
    let key = args
        .key
        .clone()
        .or_else(|| existing_key.exists().then_some(existing_key));
    let jobs = experiment.seeds as u64 * 2 * Style::ALL.len() as u64;
    let config = ReproduceConfig {
        experiment,
        out: set.dir().to_path_buf(),
        key,
    };
    let bar = progress_bar(jobs, "policies learned");
    let report = reproduce(&config, &|| bar.inc(1))?;
    bar.finish_and_clear();
    set.commit(&["report.json"])?;
    write!(out, "{}", table_text(&report))?;
    writeln!(out, "\nwrote {}", args.out.display())?;
    Ok(())
}
