//! Learning one style (`hwirl train`).

use crate::experiment::{Expert, train};

use super::prelude::*;

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("expert").required(true).multiple(true).args(["style", "demo"]))]
pub(crate) struct TrainArgs {
    /// The style to learn (its rule demonstrates it), or to score a --demo against.
    #[arg(long, value_parser = parse_style)]
    style: Option<Style>,
    /// Learn from this recorded drive (`t,lane,d1,d2,d3,action`, as `hwirl play --record`
    /// and `hwirl drive --csv` write) instead of the style's rule. Repeat it for several
    /// drives of one style: the expert's feature expectation is the mean of their zetas
    /// (each drive counts equally), and each drive is one episode for the learners that
    /// read episodes (behaviour cloning).
    #[arg(long, value_name = "FILE.csv", action = ArgAction::Append)]
    demo: Vec<PathBuf>,
    /// Without the importance rating (the paper's "original" algorithm).
    #[arg(long)]
    no_importance: bool,
    /// The learner (`hwirl learners` lists them; `--algorithm` is the old name of this
    /// flag).
    #[arg(long, alias = "algorithm", value_name = "NAME", value_parser = parse_learner)]
    learner: Option<LearnerRef>,
    /// Master seed of the demonstrations that make the PCA basis (default 1).
    #[arg(long)]
    seed: Option<u64>,
    #[command(flatten)]
    settings: super::settings::SettingsArgs,
    /// Output folder: policy.csv, reward.csv, report.json, config.toml.
    #[arg(long)]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: TrainArgs, out: &mut dyn Write) -> Result<()> {
    use super::settings::flag;
    let config = args.settings.load([
        flag("--seed", "seed", args.seed),
        flag("--learner", "learner", args.learner.map(LearnerRef::name)),
    ])?;
    let expert = if args.demo.is_empty() {
        Expert::Style(args.style.context("give --style or --demo")?)
    } else {
        Expert::Recording {
            trajectories: args
                .demo
                .iter()
                .map(|path| crate::demo::read_trajectory_csv(path))
                .collect::<Result<_, _>>()?,
            style: args.style,
        }
    };
    let set = crate::io::output_set::OutputSet::begin(
        &args.out,
        &args.demo.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
    )?;
    let trained = train(&config, &expert, !args.no_importance)?;
    // As a set: policy.csv, reward.csv, then report.json, or nothing.
    trained.write(set.dir())?;
    set.commit(&["report.json"])?;
    let d = &trained.learned.diagnostics;
    let distance = d
        .distance
        .map_or_else(String::new, |x| format!(" (|mu_E - mu| = {x:.3e})"));
    writeln!(
        out,
        "trained on {} ({}, {} rating): d = {}, {} iterations{}, output policy from iteration {}{distance}",
        if args.demo.is_empty() {
            format!("the {} rule", trained.style.map_or("?", Style::name))
        } else {
            let names: Vec<String> = args.demo.iter().map(|p| p.display().to_string()).collect();
            names.join(" + ")
        },
        config.learner.name(),
        if args.no_importance {
            "without importance"
        } else {
            "with importance"
        },
        trained.pca.d(),
        d.iterations,
        if d.converged {
            String::new()
        } else {
            crate::solve::not_converged_note("iteration cap")
        },
        d.best_iteration,
    )?;
    if let (Some(sim), Some(style)) = (trained.similarity, trained.style) {
        writeln!(
            out,
            "similarity to {style}: {:.1}% of all states, {:.1}% weighted by its visits",
            100.0 * sim.similarity_all,
            100.0 * sim.similarity_visited
        )?;
    }
    let reward = if trained.learned.w.is_some() || trained.learned.table.is_some() {
        "reward.csv, "
    } else {
        ""
    };
    writeln!(
        out,
        "wrote {}/policy.csv, {reward}report.json",
        args.out.display()
    )?;
    Ok(())
}
