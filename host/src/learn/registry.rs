//! The registry of learners: one list, looked up by name.
//!
//! Every command that learns (`train`, `reproduce`, `compare`, `bench-irl`, `irl`) takes
//! `--learner NAME` from [`LEARNERS`]; `hwirl learners` prints it. Adding a learner is one
//! line here and one file that implements [`Learner`].

use serde::Serialize;

use crate::learn::Learner;
use crate::learn::abbeel_ng::{IrlConfig, MaxMargin, Projection};
use crate::learn::bc::BehaviourCloning;
use crate::learn::deep_maxent::{DeepMaxEnt, DeepMaxEntConfig};
use crate::learn::maxent::{MaxEnt, MaxEntConfig};
use crate::learn::mwal::{Mwal, MwalConfig};
use crate::learn::settings::Registered;
use crate::learn::settings::sealed::Section;
use crate::names::{NameSet, Named, UnknownName};

/// Every learner, in report order.
pub static LEARNERS: &[&dyn Learner] = &[
    &Projection,
    &MaxMargin,
    &MaxEnt,
    &Mwal,
    &DeepMaxEnt,
    &BehaviourCloning,
];

/// `Sections` of the types `$t`, each [`Registered`] at its place `$i`.
macro_rules! sections {
    ($($t:ident $i:tt),+) => {
        /// The learners' settings types ([`crate::learn::LearnerConfig`]), one per section,
        /// in the order `config.toml` writes them: what [`crate::learn::LearnerConfigs`]
        /// holds.
        pub(crate) type Sections = ($($t,)+);
        $(
            impl Section for $t {
                fn of(sections: &Sections) -> &Self {
                    &sections.$i
                }
            }
            impl Registered for $t {}
        )+
    };
}

sections!(IrlConfig 0, MaxEntConfig 1, MwalConfig 2, DeepMaxEntConfig 3);

/// The learner named `name` (case-insensitive), if there is one.
pub fn learner(name: &str) -> Option<&'static dyn Learner> {
    LEARNERS
        .iter()
        .copied()
        .find(|l| l.name().eq_ignore_ascii_case(name))
}

/// The registry's names, comma-separated (for messages).
pub fn learner_names() -> String {
    LEARNERS
        .iter()
        .map(|l| l.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The learner named `name`.
///
/// # Errors
/// [`UnknownName::Learner`] naming `name` (its message lists every learner).
pub fn parse_learner(name: &str) -> Result<&'static dyn Learner, UnknownName> {
    learner(name).ok_or_else(|| UnknownName::Learner {
        name: name.to_owned(),
        learners: LEARNERS.iter().map(|l| l.name()).collect(),
    })
}

/// A learner of the registry, by reference: compared and serialized by its name. Only the
/// registry's learners are ones ([`LearnerSet::all`], [`Named::from_name`],
/// [`LearnerRef::default`]), so a [`LearnerSet`] holds each by its own bit.
///
/// ```compile_fail
/// // A learner outside the registry cannot become a `LearnerRef` (it would have no bit in
/// // a `LearnerSet`).
/// let _ = hwirl::learn::LearnerRef(hwirl::learn::LEARNERS[0]);
/// ```
#[derive(Clone, Copy)]
pub struct LearnerRef(pub(crate) &'static dyn Learner);

impl LearnerRef {
    /// The learner.
    pub fn get(self) -> &'static dyn Learner {
        self.0
    }

    /// Its registry name.
    pub fn name(self) -> &'static str {
        self.0.name()
    }
}

impl Default for LearnerRef {
    /// The paper's learner, the projection method.
    fn default() -> Self {
        LearnerRef(LEARNERS[0])
    }
}

impl std::fmt::Debug for LearnerRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl PartialEq for LearnerRef {
    fn eq(&self, other: &Self) -> bool {
        self.name() == other.name()
    }
}

impl Serialize for LearnerRef {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for LearnerRef {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        parse_learner(&name)
            .map(LearnerRef)
            .map_err(serde::de::Error::custom)
    }
}

impl Named for LearnerRef {
    fn all() -> impl Iterator<Item = LearnerRef> {
        LEARNERS.iter().map(|&l| LearnerRef(l))
    }

    fn name(self) -> &'static str {
        LearnerRef::name(self)
    }

    fn from_name(name: &str) -> Result<LearnerRef, UnknownName> {
        parse_learner(name).map(LearnerRef)
    }
}

impl crate::names::sealed::Sealed for LearnerRef {}

// One bit per learner.
const _: () = assert!(LEARNERS.len() <= 32);

/// A set of learners of the registry (`compare.learners`), in registry order.
pub type LearnerSet = NameSet<LearnerRef>;

impl Default for NameSet<LearnerRef> {
    /// Every learner of the registry.
    fn default() -> Self {
        LearnerSet::all()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_lowercase_and_found() {
        for (i, l) in LEARNERS.iter().enumerate() {
            assert_eq!(l.name(), l.name().to_ascii_lowercase());
            assert!(!l.summary().is_empty());
            assert_eq!(learner(l.name()).map(|x| x.name()), Some(l.name()));
            assert!(LEARNERS[..i].iter().all(|o| o.name() != l.name()));
        }
        assert!(learner("PROJECTION").is_some());
        let e = parse_learner("nope").unwrap_err();
        assert!(
            matches!(&e, UnknownName::Learner { name, .. } if name == "nope"),
            "{e:?}"
        );
        assert!(e.to_string().contains("projection"), "{e}");
    }

    #[test]
    fn learner_sets_hold_registry_learners_in_registry_order() {
        let all = LearnerSet::all();
        assert_eq!(all.len(), LEARNERS.len());
        assert_eq!(LearnerSet::default(), all);
        let pick = |names: &[&str]| -> LearnerSet {
            names
                .iter()
                .map(|n| LearnerRef(learner(n).unwrap()))
                .collect()
        };
        let set = pick(&["bc", "projection", "bc"]);
        assert_eq!(set.len(), 2);
        let names: Vec<&str> = set.members().map(LearnerRef::name).collect();
        assert_eq!(names, ["projection", "bc"]);
        assert!(
            set.contains(LearnerRef::default())
                && !LearnerSet::EMPTY.contains(LearnerRef::default())
        );
        assert!(LearnerSet::EMPTY.is_empty());
        assert_eq!(format!("{set:?}"), r#"["projection", "bc"]"#);
    }

    /// Every learner's settings section is one of [`Sections`], and every section is read
    /// by a learner.
    #[test]
    fn every_settings_section_belongs_to_a_learner() {
        use crate::learn::LearnerConfigs;
        for l in LEARNERS {
            if let Some(section) = l.settings_section() {
                assert!(
                    LearnerConfigs::sections().contains(&section),
                    "{}",
                    l.name()
                );
            }
        }
        for section in LearnerConfigs::sections() {
            assert!(
                LEARNERS
                    .iter()
                    .any(|l| l.settings_section() == Some(section)),
                "{section}"
            );
        }
    }

    #[test]
    fn a_learner_without_a_reward_ignores_the_features() {
        for l in LEARNERS {
            if !l.learns_reward() {
                assert!(!l.uses_features(), "{}", l.name());
            }
        }
    }
}
