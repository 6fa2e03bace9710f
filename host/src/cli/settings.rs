//! `--config FILE`, `--set KEY=VALUE` and `--gamma G`: the experiment settings every
//! command that runs the experiment takes (flattened into its arguments).

use std::path::PathBuf;

use crate::experiment::ExperimentConfig;
use clap::Args;

/// The settings flags.
#[derive(Debug, Clone, Default, Args)]
pub(crate) struct SettingsArgs {
    /// Settings file (TOML; every run writes the one it ran with as OUT/config.toml).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Override one setting by its dotted key, after --config (repeatable), e.g.
    /// `--set traffic.p=0.2,0.3,0.4`, `--set start.lane=1`, `--set
    /// learn.irl.max_iterations=60`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// The discount factor in [0, 1): the same as `--set gamma=G`.
    #[arg(long, value_name = "G", allow_negative_numbers = true)]
    gamma: Option<String>,
}

impl SettingsArgs {
    /// The configuration: defaults, then the file, then `flags` (the command's own
    /// options, as `KEY=VALUE`, where given), then `--set`, then `--gamma`.
    pub(crate) fn load(
        &self,
        flags: impl IntoIterator<Item = Option<String>>,
    ) -> anyhow::Result<ExperimentConfig> {
        let sets: Vec<String> = flags
            .into_iter()
            .flatten()
            .chain(self.sets.iter().cloned())
            .chain(self.gamma.iter().map(|g| format!("gamma={g}")))
            .collect();
        Ok(crate::config::load_config(self.config.as_deref(), &sets)?)
    }
}

/// `KEY=VALUE` for a flag that was given.
pub(crate) fn flag<T: std::fmt::Display>(key: &str, value: Option<T>) -> Option<String> {
    value.map(|v| format!("{key}={v}"))
}
