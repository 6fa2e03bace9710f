//! The registry of learners (`hwirl learners`).

use super::prelude::*;

/// Run the command.
pub(crate) fn run(out: &mut dyn Write) -> Result<()> {
    writeln!(out, "{:<11} {:<7} method", "learner", "reward")?;
    for l in crate::learn::LEARNERS {
        let reward = if l.learns_reward() { "yes" } else { "no" };
        writeln!(out, "{:<11} {reward:<7} {}", l.name(), l.summary())?;
    }
    Ok(())
}
