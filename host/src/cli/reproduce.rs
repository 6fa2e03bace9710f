//! The paper's experiment (`hwirl reproduce`).

use hwirl::{ExperimentConfig, ReproduceConfig, reproduce, table_text};

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct ReproduceArgs {
    /// First master seed (demonstrations, initial policies, evaluation drives).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number of seeds: seed, seed + 1, ... (means and standard deviations over them).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
    seeds: u64,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// The learner (`hwirl learners` lists them; `--algorithm` is the old name of this
    /// flag).
    #[arg(long, alias = "algorithm", value_name = "NAME", default_value = "projection", value_parser = parse_learner)]
    learner: LearnerRef,
    /// Probability of a random action in the demonstrations (human imperfection).
    #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
    noise: f64,
    /// Do not draw the per-style time-space strips.
    #[arg(long)]
    no_strips: bool,
    /// Do not export signed images of the learned policies.
    #[arg(long)]
    no_images: bool,
    /// Secret key that signs the images (default: OUT/keys/hwirl.key, generated if missing).
    #[arg(long, value_name = "KEY")]
    key: Option<PathBuf>,
}

/// Run the command.
pub(crate) fn run(args: ReproduceArgs, out: &mut dyn Write) -> Result<()> {
    // Every output goes into a temporary folder beside --out and is moved in at the end,
    // report.json last; an existing OUT/keys/hwirl.key stays where it is and signs.
    let set = hwirl::OutputSet::begin(
        &args.out,
        &[args.key.as_deref()]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>(),
    )?;
    let existing_key = args.out.join("keys").join(hwirl::SECRET_KEY_FILE);
    let key = args
        .key
        .clone()
        .or_else(|| existing_key.exists().then_some(existing_key));
    let config = ReproduceConfig {
        seeds: args.seeds as usize,
        experiment: ExperimentConfig {
            seed: args.seed,
            demo_noise: args.noise,
            learner: args.learner,
            ..ExperimentConfig::default()
        },
        out: set.dir().to_path_buf(),
        strips: !args.no_strips,
        images: !args.no_images,
        key,
    };
    let jobs = args.seeds * 2 * Style::ALL.len() as u64;
    // Drawn on stderr only when it is a terminal: piped output is just the result.
    let bar = indicatif::ProgressBar::new(jobs).with_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} policies learned",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let report = reproduce(&config, &|| bar.inc(1))?;
    bar.finish_and_clear();
    set.commit(&["report.json"])?;
    write!(out, "{}", table_text(&report))?;
    writeln!(out, "\nwrote {}", args.out.display())?;
    Ok(())
}
