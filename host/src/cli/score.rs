//! Scoring a policy file (`hwirl score`).

use crate::eval::{ScoreInput, ScoreReference, score_files};
use crate::experiment::ExperimentConfig;

use super::prelude::*;

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("against").required(true).args(["style", "reference"]))]
pub(crate) struct ScoreArgs {
    /// The policy to score: `state,action` with every highway state (what `train`,
    /// `reproduce`, `solve --highway` and `irl` on the exported highway write).
    #[arg(long, value_name = "FILE.csv")]
    policy: PathBuf,
    /// Compare with this style's rule.
    #[arg(long, value_parser = parse_style)]
    style: Option<Style>,
    /// Compare with another policy file (`state,action`).
    #[arg(long, value_name = "FILE.csv")]
    reference: Option<PathBuf>,
    /// Weigh the states by this demonstration's discounted visit frequency (a drive,
    /// `t,lane,d1,d2,d3,action`, or `episode,t,state,action` demonstrations) instead of
    /// the style's (or reference policy's) own exact visits from the start distribution.
    #[arg(long, value_name = "DEMO.csv")]
    visits: Option<PathBuf>,
    /// Print the result as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Run the command.
pub(crate) fn run(args: ScoreArgs, out: &mut dyn Write) -> Result<()> {
    let experiment = ExperimentConfig::default();
    let reference = match (args.style, args.reference) {
        (Some(style), None) => ScoreReference::Style(style),
        (None, Some(path)) => ScoreReference::Policy(path),
        _ => bail!("give exactly one of --style and --reference"),
    };
    let report = score_files(&ScoreInput {
        policy: args.policy,
        reference,
        visits: args.visits,
        gamma: experiment.gamma,
        traffic: experiment.traffic,
        start: experiment.start,
    })?;
    if args.json {
        writeln!(out, "{}", serde_json::to_string(&report)?)?;
    } else {
        writeln!(out, "{}", report.line())?;
    }
    Ok(())
}
