//! Solving an MDP for a reward (`hwirl solve`).

use super::prelude::*;

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("model").required(true).args(["mdp", "highway"]))]
pub(crate) struct SolveArgs {
    /// An MDP folder (transitions.csv, start.csv).
    #[arg(long, value_name = "DIR")]
    mdp: Option<PathBuf>,
    /// The built-in highway, solved through its factored transitions.
    #[arg(long)]
    highway: bool,
    /// The reward: `state,action,reward` (unlisted pairs have reward 0).
    #[arg(long, value_name = "FILE.csv")]
    reward: PathBuf,
    /// Discount factor in [0, 1) (a negative one is read, and refused by the range check).
    #[arg(long, default_value_t = 0.999, allow_negative_numbers = true)]
    gamma: f64,
    /// Sup-norm tolerance on the values, relative to the reward's value scale
    /// max|r|/(1 - gamma): the values end within tolerance x max|r|/(1 - gamma) of the
    /// optimal ones, whatever the reward's units. A positive finite number.
    #[arg(long, default_value_t = crate::experiment::SOLVE_TOLERANCE, conflicts_with = "absolute_tolerance", allow_hyphen_values = true)]
    tolerance: f64,
    /// Sup-norm tolerance on the values in the reward's own units, instead of
    /// --tolerance's relative one. A positive finite number. Example:
    /// `--absolute-tolerance 1e-9`.
    #[arg(long, value_name = "TOLERANCE", allow_hyphen_values = true)]
    absolute_tolerance: Option<f64>,
    /// The method: `vi` (value iteration) or `pi` (policy iteration: each policy's values
    /// by a Krylov solve, BiCGSTAB, far fewer sweeps on slowly mixing MDPs at gamma near
    /// 1); both report the same error bound. Example: `--method pi`.
    #[arg(long, value_name = "vi|pi", default_value_t = crate::solve::SolveMethod::Vi)]
    method: crate::solve::SolveMethod,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: SolveArgs, out: &mut dyn Write) -> Result<()> {
    let source = match &args.mdp {
        Some(dir) => crate::experiment::MdpSource::Folder(dir.clone()),
        None => crate::experiment::MdpSource::Highway,
    };
    let tolerance = match args.absolute_tolerance {
        Some(t) => crate::experiment::SolveTolerance::Absolute(t),
        None => crate::experiment::SolveTolerance::Relative(args.tolerance),
    };
    let report = crate::experiment::solve(
        &source,
        &args.reward,
        args.gamma,
        tolerance,
        args.method,
        &args.out,
    )?;
    writeln!(out, "{}; wrote {}", report.line(), args.out.display())?;
    Ok(())
}
