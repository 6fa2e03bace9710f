//! `--config FILE`, `--set KEY=VALUE` and `--gamma G`: the experiment settings every
//! command that runs the experiment takes (flattened into its arguments).

use std::path::PathBuf;

use crate::config::{Origin, parse_value, set_value};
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
    /// The flag given first (`--config`, `--set` or `--gamma`), if any: for a command
    /// that takes settings only in one of its modes.
    pub(crate) fn first_given(&self) -> Option<&'static str> {
        if self.config.is_some() {
            Some("--config")
        } else if !self.sets.is_empty() {
            Some("--set")
        } else {
            self.gamma.as_ref().map(|_| "--gamma")
        }
    }

    /// The configuration: defaults, then the file, then `flags` (the command's own
    /// options that set a key, where given), then `--set`, then `--gamma`. An error names
    /// what the user typed: `--seed 5`, `--set seed=5` or the file's line.
    pub(crate) fn load(
        &self,
        flags: impl IntoIterator<Item = Option<Flag>>,
    ) -> anyhow::Result<ExperimentConfig> {
        Ok(self.load_beside(flags, None)?.0)
    }

    /// [`SettingsArgs::load`] of a file that may also hold the top-level table `extra` of
    /// the command's own (`hwirl sweep`'s `[sweep]`): the configuration and that table.
    pub(crate) fn load_beside(
        &self,
        flags: impl IntoIterator<Item = Option<Flag>>,
        extra: Option<&str>,
    ) -> anyhow::Result<(ExperimentConfig, Option<toml::Value>)> {
        let (mut config, table) = match &self.config {
            Some(path) => crate::config::read_config_beside(path, extra)?,
            None => (ExperimentConfig::default(), None),
        };
        for Flag { option, key, value } in flags.into_iter().flatten() {
            let origin = Origin::Option {
                option,
                argument: value.clone(),
            };
            config = set_value(&config, key, parse_value(&value), &origin)?;
        }
        for set in &self.sets {
            config = crate::config::apply_set(&config, set)?;
        }
        if let Some(gamma) = &self.gamma {
            let origin = Origin::Option {
                option: "--gamma",
                argument: gamma.clone(),
            };
            config = set_value(&config, "gamma", parse_value(gamma), &origin)?;
        }
        Ok((config, table))
    }
}

/// A command's own option that sets a key of the configuration (`--seed 5` sets `seed`).
pub(crate) struct Flag {
    /// The option as the user types it (`--seed`).
    option: &'static str,
    /// The dotted key it sets.
    key: &'static str,
    /// Its value, as `--set` would read it.
    value: String,
}

/// The [`Flag`] `option` (setting `key`) when it was given.
pub(crate) fn flag<T: std::fmt::Display>(
    option: &'static str,
    key: &'static str,
    value: Option<T>,
) -> Option<Flag> {
    value.map(|v| Flag {
        option,
        key,
        value: v.to_string(),
    })
}
