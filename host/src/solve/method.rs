//! How to solve an MDP for a reward, by name ([`SolveMethod`]), and the one wording of a
//! run that stopped at its cap.

use std::fmt;
use std::str::FromStr;

/// The one wording printed beside a single run (a learner's, a solver's) that stopped at
/// its `cap` before its tolerance, e.g. `not_converged_note("iteration cap")`; the count
/// over several runs is `crate::report`'s line.
pub(crate) fn not_converged_note(cap: &str) -> String {
    format!(" (NOT CONVERGED: stopped at its {cap})")
}

/// How to solve an MDP for a reward: `vi` or `pi` by name.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum SolveMethod {
    /// [`super::value_iteration`].
    #[default]
    Vi,
    /// [`super::policy_iteration`] with its default Krylov and fallback settings.
    Pi,
}

impl SolveMethod {
    /// Every method, in the order of their names in help texts.
    pub const ALL: [SolveMethod; 2] = [SolveMethod::Vi, SolveMethod::Pi];

    /// The method's name: `vi` or `pi`.
    pub fn name(self) -> &'static str {
        match self {
            SolveMethod::Vi => "vi",
            SolveMethod::Pi => "pi",
        }
    }
}

impl fmt::Display for SolveMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not a [`SolveMethod`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown solve method {0:?} (expected vi or pi)")]
pub struct UnknownMethod(pub String);

impl FromStr for SolveMethod {
    type Err = UnknownMethod;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SolveMethod::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownMethod(s.to_string()))
    }
}
