//! The learners' own settings, as linfa's algorithms have theirs: each learner with
//! settings has a type of its own ([`crate::learn::IrlConfig`],
//! [`crate::learn::MaxEntConfig`], [`crate::learn::MwalConfig`]) with documented defaults
//! and a [`LearnerConfig::check`] that every entry point runs before any work, and
//! [`LearnerConfigs`] holds one of each, by type, for the registry's learners.
//!
//! A configuration file has one section per type, `[learn.SECTION]`
//! ([`LearnerConfig::SECTION`]), and `--set learn.SECTION.KEY=VALUE` sets one key of it.
//! The discount and the seed are not settings of a learner: they come from the
//! [`crate::learn::Problem`].
//!
//! Adding a learner with settings is its type, implementing [`LearnerConfig`], and its
//! place in the registry's list of sections (`SECTIONS` beside `LEARNERS` in
//! `registry.rs`); no shared record changes.
//!
//! ```
//! use hwirl::learn::{LearnerConfig, MaxEntConfig, LearnerConfigs};
//!
//! let mut settings = LearnerConfigs::default();
//! assert_eq!(settings.get::<MaxEntConfig>(), MaxEntConfig::default());
//! let mut maxent = MaxEntConfig::default();
//! maxent.l2 = 0.5;
//! settings.set(maxent).unwrap();
//! assert_eq!(settings.get::<MaxEntConfig>().l2, 0.5);
//! // Out-of-range settings are refused by their own check, naming the key.
//! let mut bad = MaxEntConfig::default();
//! bad.memory = 0;
//! assert_eq!(bad.check().unwrap_err().to_string(), "learn.maxent.memory: must be at least 1, got 0");
//! assert!(settings.set(bad).is_err());
//! ```

use std::any::Any;
use std::fmt;

use serde::de::{DeserializeOwned, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A learner's own settings: documented defaults, a range check, and its section
/// `learn.SECTION` of a configuration.
pub trait LearnerConfig:
    Any + Clone + fmt::Debug + PartialEq + Default + Serialize + DeserializeOwned + Send + Sync
{
    /// The section: `[learn.SECTION]` in configuration files, `learn.SECTION.KEY` for
    /// `--set`.
    const SECTION: &'static str;

    /// Check every range the types do not make.
    ///
    /// # Errors
    /// The first [`SettingError`], naming its key.
    fn check(&self) -> Result<(), SettingError>;
}

/// A learner's setting out of range.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("learn.{section}.{key}: must be {rule}, got {got}")]
pub struct SettingError {
    /// The settings' section ([`LearnerConfig::SECTION`]).
    pub section: &'static str,
    /// The key in the section.
    pub key: &'static str,
    /// The range, in words (`positive`, `at least 1`, `in (0, 1)`).
    pub rule: &'static str,
    /// The value given.
    pub got: f64,
}

impl SettingError {
    /// The dotted key, `learn.SECTION.KEY`.
    pub fn dotted_key(&self) -> String {
        format!("learn.{}.{}", self.section, self.key)
    }

    /// What is wrong, without the key: `must be RULE, got VALUE`.
    pub fn problem(&self) -> String {
        format!("must be {}, got {}", self.rule, self.got)
    }
}

/// A check of one setting of section `C`: `Ok` when `ok`, else the [`SettingError`] of
/// `key`.
pub(crate) fn require<C: LearnerConfig>(
    ok: bool,
    key: &'static str,
    rule: &'static str,
    got: f64,
) -> Result<(), SettingError> {
    if ok {
        Ok(())
    } else {
        Err(SettingError {
            section: C::SECTION,
            key,
            rule,
            got,
        })
    }
}

/// Check that each `(key, value)` of section `C` is a positive finite number (the rule of
/// every tolerance).
pub(crate) fn require_positive<C: LearnerConfig>(
    settings: &[(&'static str, f64)],
) -> Result<(), SettingError> {
    for &(key, x) in settings {
        require::<C>(x.is_finite() && x > 0.0, key, "positive", x)?;
    }
    Ok(())
}

/// Check that each `(key, count)` of section `C` is at least 1.
pub(crate) fn require_at_least_one<C: LearnerConfig>(
    settings: &[(&'static str, usize)],
) -> Result<(), SettingError> {
    for &(key, n) in settings {
        require::<C>(n > 0, key, "at least 1", n as f64)?;
    }
    Ok(())
}

/// A [`LearnerConfig`] that is a section of the registry (`Sections` beside `LEARNERS` in
/// `registry.rs`), so that [`LearnerConfigs`] holds one: the only settings
/// [`LearnerConfigs::get`] reads. Sealed: the registry's list implements it.
///
/// ```compile_fail
/// use hwirl::learn::{LearnerConfig, LearnerConfigs, SettingError};
/// // Settings that no learner of the registry reads ...
/// #[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
/// struct Other;
/// impl LearnerConfig for Other {
///     const SECTION: &'static str = "other";
///     fn check(&self) -> Result<(), SettingError> {
///         Ok(())
///     }
/// }
/// // ... are no section of LearnerConfigs: reading them is an error, not their defaults.
/// let _ = LearnerConfigs::default().get::<Other>();
/// ```
pub trait Registered: LearnerConfig + sealed::Section {}

/// The registry's access to its sections, out of reach of other crates.
pub(crate) mod sealed {
    use crate::learn::registry::Sections;

    /// Where a registered settings type is in the registry's list.
    pub trait Section {
        /// This type's value in `sections`.
        fn of(sections: &Sections) -> &Self;
    }
}

/// Settings that [`LearnerConfigs::set`] could not take.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SetConfigError {
    /// The type is no section of the registry's learners.
    #[error("no learner of the registry reads settings of section `{0}`")]
    NotRegistered(&'static str),
    /// A setting is out of range.
    #[error(transparent)]
    Setting(#[from] SettingError),
}

/// The settings of every learner of the registry, one [`LearnerConfig`] of each type
/// (their defaults unless set). Each learner reads its own with [`LearnerConfigs::get`].
/// Serialized as a map from section to settings, in the registry's order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LearnerConfigs(pub(crate) crate::learn::registry::Sections);

impl LearnerConfigs {
    /// The settings of type `C`, a section of the registry ([`Registered`]: settings that
    /// no learner reads do not compile here, rather than reading as defaults).
    pub fn get<C: Registered>(&self) -> C {
        C::of(&self.0).clone()
    }

    /// Set the settings of type `C`, after their [`LearnerConfig::check`].
    ///
    /// # Errors
    /// [`SetConfigError::Setting`] when a setting is out of range,
    /// [`SetConfigError::NotRegistered`] when no learner reads `C`; nothing changes.
    pub fn set<C: LearnerConfig>(&mut self, config: C) -> Result<(), SetConfigError> {
        config.check()?;
        let slot = self
            .0
            .find_mut(std::any::TypeId::of::<C>())
            .and_then(|s| s.downcast_mut::<C>())
            .ok_or(SetConfigError::NotRegistered(C::SECTION))?;
        *slot = config;
        Ok(())
    }

    /// The same settings with `config` set ([`LearnerConfigs::set`]).
    ///
    /// # Errors
    /// As [`LearnerConfigs::set`].
    pub fn with<C: LearnerConfig>(mut self, config: C) -> Result<LearnerConfigs, SetConfigError> {
        self.set(config)?;
        Ok(self)
    }

    /// Check every section ([`LearnerConfig::check`]), in the registry's order.
    ///
    /// # Errors
    /// The first [`SettingError`].
    pub fn check(&self) -> Result<(), SettingError> {
        self.0.check()
    }

    /// The section names of the registry, in order.
    pub fn sections() -> &'static [&'static str] {
        crate::learn::registry::Sections::NAMES
    }

    /// Section `section`, serializing as its settings (for training fingerprints), if the
    /// registry has that section.
    pub(crate) fn section<'a>(&'a self, section: &'a str) -> Option<SectionRef<'a>> {
        LearnerConfigs::sections()
            .contains(&section)
            .then_some(SectionRef(self, section))
    }
}

/// One section of [`LearnerConfigs`], serializing as that section's settings.
pub(crate) struct SectionRef<'a>(&'a LearnerConfigs, &'a str);

impl Serialize for SectionRef<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        (self.0).0.write_one(self.1, serializer)
    }
}

/// A list of [`LearnerConfig`] types, one value of each: implemented for tuples, so that
/// the registry names its sections as one type.
pub(crate) trait SectionList:
    Clone + fmt::Debug + PartialEq + Default + Send + Sync + Sized
{
    /// The sections, in order.
    const NAMES: &'static [&'static str];
    /// The value of the type `id`, to change.
    fn find_mut(&mut self, id: std::any::TypeId) -> Option<&mut dyn Any>;
    /// Check every value.
    fn check(&self) -> Result<(), SettingError>;
    /// Serialize section `section` (nothing for no such section: [`LearnerConfigs::section`]
    /// hands out only the registry's).
    fn write_one<S: Serializer>(&self, section: &str, serializer: S) -> Result<S::Ok, S::Error>;
    /// Read the value of the map's next entry into section `key`; `false` if there is no
    /// such section.
    fn read<'de, A: MapAccess<'de>>(&mut self, key: &str, map: &mut A) -> Result<bool, A::Error>;
    /// Write every section into `map`.
    fn write<S: SerializeMap>(&self, map: &mut S) -> Result<(), S::Error>;
}

macro_rules! section_list {
    ($($t:ident $i:tt),+) => {
        impl<$($t: LearnerConfig),+> SectionList for ($($t,)+) {
            const NAMES: &'static [&'static str] = &[$($t::SECTION),+];
            fn find_mut(&mut self, id: std::any::TypeId) -> Option<&mut dyn Any> {
                $(if id == std::any::TypeId::of::<$t>() {
                    return Some(&mut self.$i);
                })+
                None
            }
            fn check(&self) -> Result<(), SettingError> {
                $(self.$i.check()?;)+
                Ok(())
            }
            fn write_one<Ser: Serializer>(
                &self,
                section: &str,
                serializer: Ser,
            ) -> Result<Ser::Ok, Ser::Error> {
                $(if section == $t::SECTION {
                    return self.$i.serialize(serializer);
                })+
                serializer.serialize_unit()
            }
            fn read<'de, Map: MapAccess<'de>>(
                &mut self,
                key: &str,
                map: &mut Map,
            ) -> Result<bool, Map::Error> {
                $(if key == $t::SECTION {
                    self.$i = map.next_value::<$t>()?;
                    return Ok(true);
                })+
                Ok(false)
            }
            fn write<Map: SerializeMap>(&self, map: &mut Map) -> Result<(), Map::Error> {
                $(map.serialize_entry($t::SECTION, &self.$i)?;)+
                Ok(())
            }
        }
    };
}

section_list!(A 0);
section_list!(A 0, B 1);
section_list!(A 0, B 1, C 2);
section_list!(A 0, B 1, C 2, D 3);
section_list!(A 0, B 1, C 2, D 3, E 4);
section_list!(A 0, B 1, C 2, D 3, E 4, F 5);
section_list!(A 0, B 1, C 2, D 3, E 4, F 5, G 6);
section_list!(A 0, B 1, C 2, D 3, E 4, F 5, G 6, H 7);

impl Serialize for LearnerConfigs {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(LearnerConfigs::sections().len()))?;
        self.0.write(&mut map)?;
        map.end()
    }
}

impl<'de> Deserialize<'de> for LearnerConfigs {
    /// Any subset of the sections (the rest keep their defaults); an unknown section is an
    /// error listing the known ones. Ranges are not checked here ([`LearnerConfigs::check`]).
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<LearnerConfigs, D::Error> {
        struct Sections;
        impl<'de> Visitor<'de> for Sections {
            type Value = LearnerConfigs;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a table of learners' settings")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<LearnerConfigs, A::Error> {
                let mut settings = LearnerConfigs::default();
                while let Some(key) = map.next_key::<String>()? {
                    if !settings.0.read(&key, &mut map)? {
                        return Err(serde::de::Error::unknown_field(
                            &key,
                            LearnerConfigs::sections(),
                        ));
                    }
                }
                Ok(settings)
            }
        }
        deserializer.deserialize_map(Sections)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::{IrlConfig, MaxEntConfig, MwalConfig};

    #[test]
    fn every_section_round_trips_through_toml_and_unknown_ones_are_named() {
        let mut s = LearnerConfigs::default();
        s.set(IrlConfig {
            epsilon: 0.5,
            ..IrlConfig::default()
        })
        .unwrap();
        s.set(MwalConfig {
            beta: Some(0.25),
            ..MwalConfig::default()
        })
        .unwrap();
        let text = toml::to_string(&s).unwrap();
        assert!(text.starts_with("[irl]\nepsilon = 0.5\n"), "{text}");
        let back: LearnerConfigs = toml::from_str(&text).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.get::<MwalConfig>().beta, Some(0.25));
        assert_eq!(back.get::<MaxEntConfig>(), MaxEntConfig::default());
        let e = toml::from_str::<LearnerConfigs>("[nope]\nx = 1\n").unwrap_err();
        assert!(
            e.message()
                .starts_with("unknown field `nope`, expected one of `irl`, `maxent`, `mwal`"),
            "{e}"
        );
        assert_eq!(
            LearnerConfigs::sections(),
            ["irl", "maxent", "mwal", "deep_maxent"]
        );
    }

    /// A type that no learner reads is refused, not silently dropped.
    #[test]
    fn settings_of_no_registered_section_are_refused() {
        #[derive(Debug, Clone, PartialEq, Default, Serialize, serde::Deserialize)]
        struct Other;
        impl LearnerConfig for Other {
            const SECTION: &'static str = "other";
            fn check(&self) -> Result<(), SettingError> {
                Ok(())
            }
        }
        let mut s = LearnerConfigs::default();
        assert_eq!(s.set(Other), Err(SetConfigError::NotRegistered("other")));
        assert_eq!(s, LearnerConfigs::default());
        assert!(s.section("other").is_none());
        let maxent = serde_json::to_string(&s.section("maxent").unwrap()).unwrap();
        assert!(
            maxent.starts_with(r#"{"gradient_tolerance":0.01,"#),
            "{maxent}"
        );
    }
}
