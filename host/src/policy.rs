//! Tabular policies: one action for each of the 5000 highway states.
//!
//! The CSV form is `state,action` with a header and one row per state (all 5000, any
//! order), using the dense state index of [`hwirl_core::highway`]. It is what
//! `hwirl reproduce` and `hwirl train` write and what `hwirl drive --policy` reads.
//!
//! ```
//! use hwirl::core::style::Style;
//! use hwirl::policy::TabularPolicy;
//!
//! // A style's rule as a table, written as CSV and read back.
//! let table = TabularPolicy::from_policy(&Style::MN);
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("policy.csv");
//! table.write_csv(&path).unwrap();
//! assert_eq!(TabularPolicy::read_csv(&path).unwrap(), table);
//! assert_eq!(table.similarity(&TabularPolicy::from_policy(&Style::MN)), 1.0);
//! ```

use std::io;
use std::path::Path;

use hwirl_core::highway::{Action, STATES, State};
use hwirl_core::style::Policy;

use crate::io::files::{CsvFile, InputError, write_atomically};

/// A deterministic policy stored as one action per state, indexed by state index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TabularPolicy {
    actions: Vec<Action>,
}

impl TabularPolicy {
    /// The table of `policy` over all 5000 states.
    pub fn from_policy<P: Policy + ?Sized>(policy: &P) -> TabularPolicy {
        TabularPolicy {
            actions: State::all().map(|s| policy.action(s)).collect(),
        }
    }

    /// A table from 5000 actions in state-index order, or `None` for another length.
    pub fn from_actions(actions: Vec<Action>) -> Option<TabularPolicy> {
        (actions.len() == STATES).then_some(TabularPolicy { actions })
    }

    /// A table from 5000 action indices in state-index order (what a learner returns), or
    /// `None` for another length or an index that is not an action.
    pub fn from_indices(actions: &[u8]) -> Option<TabularPolicy> {
        let actions: Option<Vec<Action>> = actions.iter().map(|&a| Action::from_index(a)).collect();
        TabularPolicy::from_actions(actions?)
    }

    /// The action indices in state-index order.
    pub fn indices(&self) -> Vec<u8> {
        self.actions.iter().map(|a| a.index()).collect()
    }

    /// The actions in state-index order.
    pub fn actions(&self) -> &[Action] {
        &self.actions
    }

    /// Fraction of the 5000 states where `self` and `other` choose the same action: the
    /// paper's policy similarity.
    pub fn similarity(&self, other: &TabularPolicy) -> f64 {
        let same = self
            .actions
            .iter()
            .zip(&other.actions)
            .filter(|(a, b)| a == b)
            .count();
        same as f64 / STATES as f64
    }

    /// Similarity weighted by `weights` over states (e.g. a style's visit frequencies);
    /// `weights` has one non-negative entry per state. Returns 0 when all weights are 0.
    pub fn weighted_similarity(&self, other: &TabularPolicy, weights: &[f64]) -> f64 {
        let (mut same, mut total) = (0.0, 0.0);
        for ((a, b), &w) in self.actions.iter().zip(&other.actions).zip(weights) {
            total += w;
            if a == b {
                same += w;
            }
        }
        if total > 0.0 { same / total } else { 0.0 }
    }

    /// Read a `state,action` CSV naming every state exactly once.
    pub fn read_csv(path: &Path) -> Result<TabularPolicy, InputError> {
        TabularPolicy::from_csv(&CsvFile::read(path)?)
    }

    /// Parse a `state,action` table already read.
    pub fn from_csv(csv: &CsvFile) -> Result<TabularPolicy, InputError> {
        csv.expect_header(&["state", "action"])?;
        let mut actions: Vec<Option<Action>> = vec![None; STATES];
        for row in csv.rows() {
            let s = row.index(0, STATES)?;
            let a = row.index(1, hwirl_core::highway::ACTIONS)?;
            let slot = &mut actions[s];
            if slot.is_some() {
                return Err(row.error(format!("state {s} appears twice")));
            }
            *slot = Action::from_index(a as u8);
        }
        if let Some(missing) = actions.iter().position(Option::is_none) {
            let count = actions.iter().filter(|a| a.is_none()).count();
            return Err(InputError::whole(
                csv.path(),
                format!(
                    "{count} of {STATES} states have no action (first missing: state {missing}): \
                     a highway policy is needed, one action for each of the {STATES} highway \
                     states (as train, reproduce and solve --highway write), not another MDP's"
                ),
            ));
        }
        Ok(TabularPolicy {
            actions: actions.into_iter().flatten().collect(),
        })
    }

    /// Write the `state,action` CSV atomically.
    pub fn write_csv(&self, path: &Path) -> io::Result<()> {
        write_atomically(path, |w| {
            writeln!(w, "state,action")?;
            for (s, a) in self.actions.iter().enumerate() {
                writeln!(w, "{s},{}", a.index())?;
            }
            Ok(())
        })
    }
}

impl Policy for TabularPolicy {
    fn action(&self, state: State) -> Action {
        // The table has exactly STATES entries and every state index is below STATES.
        self.actions[usize::from(state.index())]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hwirl_core::style::Style;

    #[test]
    fn csv_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("p.csv");
        let t = TabularPolicy::from_policy(&Style::LM3);
        t.write_csv(&p).unwrap();
        assert_eq!(TabularPolicy::read_csv(&p).unwrap(), t);
        assert_eq!(t.similarity(&t), 1.0);
    }

    fn parse(text: &str) -> Result<TabularPolicy, String> {
        CsvFile::parse(Path::new("p.csv"), text)
            .and_then(|c| TabularPolicy::from_csv(&c))
            .map_err(|e| e.to_string())
    }

    #[test]
    fn bad_policy_files_are_refused_with_file_and_line() {
        assert_eq!(
            parse("").unwrap_err(),
            "p.csv: empty file (expected a header row)"
        );
        assert_eq!(
            parse("s,a\n0,1\n").unwrap_err(),
            "p.csv:1: wrong header: expected `state,action`, found `s,a`"
        );
        assert_eq!(
            parse("state,action\n0,1\n1\n").unwrap_err(),
            "p.csv:3: expected 2 fields (state,action), found 1"
        );
        assert_eq!(
            parse("state,action\n0,x\n").unwrap_err(),
            "p.csv:2: field `action`: expected a non-negative integer, found `x`"
        );
        assert_eq!(
            parse("state,action\n5000,1\n").unwrap_err(),
            "p.csv:2: field `state`: 5000 is out of range (expected 0..5000)"
        );
        assert_eq!(
            parse("state,action\n0,5\n").unwrap_err(),
            "p.csv:2: field `action`: 5 is out of range (expected 0..5)"
        );
        assert_eq!(
            parse("state,action\n0,1\n0,2\n").unwrap_err(),
            "p.csv:3: state 0 appears twice"
        );
        assert_eq!(
            parse("state,action\n0,1\n").unwrap_err(),
            "p.csv: 4999 of 5000 states have no action (first missing: state 1): a highway \
             policy is needed, one action for each of the 5000 highway states (as train, \
             reproduce and solve --highway write), not another MDP's"
        );
    }

    #[test]
    fn weighted_similarity_uses_weights() {
        let a = TabularPolicy::from_policy(&Style::LA);
        let b = TabularPolicy::from_policy(&Style::LN);
        let mut w = vec![0.0; STATES];
        w[0] = 1.0; // lane 0, d = 0,0,0: LN goes to lane 1 (level car falls behind), as LA
        assert_eq!(a.weighted_similarity(&b, &w), 1.0);
        assert_eq!(a.weighted_similarity(&b, &vec![0.0; STATES]), 0.0);
        assert!(a.similarity(&b) < 1.0);
    }
}
