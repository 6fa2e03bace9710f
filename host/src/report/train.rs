//! The files of `hwirl train`: what [`train`](crate::experiment::train) learned, written
//! as `policy.csv`, `reward.csv`, `report.json` and `config.toml`.

use std::path::{Path, PathBuf};

use hwirl_core::highway::ACTIONS;

use crate::config::{CONFIG_FILE, write_config};
use crate::experiment::{TrainError, Trained};
use crate::folder::{write_policy, write_reward};
use crate::io::files::write_json_atomically;

impl Trained {
    /// Write `policy.csv`, `reward.csv` (for a learner that learns a reward) and
    /// `report.json` and `config.toml` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), TrainError> {
        let err = |path: PathBuf| move |source| TrainError::Write { path, source };
        let policy: Vec<u8> = self.policy.actions().iter().map(|a| a.index()).collect();
        let p = dir.join("policy.csv");
        write_policy(&p, &policy).map_err(err(p.clone()))?;
        if let Some(reward) = self.reward() {
            let r = dir.join("reward.csv");
            write_reward(&r, &reward, ACTIONS).map_err(err(r.clone()))?;
        }
        let j = dir.join("report.json");
        write_json_atomically(&j, &self.report()).map_err(err(j.clone()))?;
        let c = dir.join(CONFIG_FILE);
        write_config(dir, &self.config).map_err(err(c))?;
        Ok(())
    }
}
