//! Sets of named things in a configuration (the test styles, the learners `compare`
//! runs): one bit per member of a fixed list, written as a list of names (`["LM3", "RM3"]`;
//! in `--set`, `LM3,RM3`) and iterated in the list's order.
//!
//! ```
//! use hwirl::core::style::Style;
//! use hwirl::names::StyleSet;
//!
//! // The paper's test styles, in Table 1 order, as a configuration writes them.
//! let set = StyleSet::paper();
//! assert_eq!(set.members().collect::<Vec<_>>(), [Style::LM3, Style::RM3]);
//! assert!(set.contains(Style::LM3) && !set.contains(Style::LN));
//! ```

use std::fmt;
use std::marker::PhantomData;

use hwirl_core::style::Style;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A member of a fixed, ordered list of at most 32 that configurations name: a style of
/// Table 1, a learner of the registry.
///
/// The trait is sealed (implemented only by [`Style`] and [`crate::learn::LearnerRef`], whose
/// values are all listed), so a [`NameSet`] can hold every value of its member type:
/// a value outside the list cannot exist, and so cannot silently take another
/// member's bit.
///
/// ```compile_fail
/// // Not implementable outside hwirl: a type whose `all` leaves values out cannot be one.
/// #[derive(Clone, Copy, PartialEq)]
/// struct Mine;
/// impl hwirl::names::Named for Mine {
///     fn all() -> impl Iterator<Item = Mine> {
///         std::iter::empty()
///     }
///     fn name(self) -> &'static str {
///         "mine"
///     }
///     fn from_name(_: &str) -> Result<Mine, hwirl::names::UnknownName> {
///         Ok(Mine)
///     }
/// }
/// ```
pub trait Named: sealed::Sealed + Copy + PartialEq + 'static {
    /// Every member, in list order.
    fn all() -> impl Iterator<Item = Self>;
    /// Its name in configurations.
    fn name(self) -> &'static str;
    /// The member named `name`.
    ///
    /// # Errors
    /// [`UnknownName`] naming it (its message, one line, says where the names are listed).
    fn from_name(name: &str) -> Result<Self, UnknownName>;
}

/// A name that is no member of its [`Named`] list: the name as given.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum UnknownName {
    /// Not a style of Table 1.
    #[error("unknown style {0:?} (`hwirl styles` lists them)")]
    Style(String),
    /// Not a learner of the registry: the name and the registry's names, which the
    /// message lists.
    #[error("unknown learner `{name}` (learners: {})", .learners.join(", "))]
    Learner {
        /// The name as given.
        name: String,
        /// Every learner's name, in registry order.
        learners: Vec<&'static str>,
    },
}

/// The seal of [`Named`]: only hwirl's fully listed types implement it.
pub(crate) mod sealed {
    /// Implemented by the types whose every value [`super::Named::all`] lists.
    pub trait Sealed {}
}

impl sealed::Sealed for Style {}

/// A set of members of a [`Named`] list.
pub struct NameSet<T>(u32, PhantomData<T>);

impl<T: Named> NameSet<T> {
    /// No member.
    pub const EMPTY: NameSet<T> = NameSet(0, PhantomData);

    /// Every member of the list.
    pub fn all() -> NameSet<T> {
        T::all().collect()
    }

    /// The bit of `member`: its place in [`Named::all`]. Every value of a `Named` type is
    /// listed (the trait is sealed), so every value has its own bit; were one ever not
    /// listed, it would have none (it is in no set), never another member's.
    fn bit(member: T) -> u32 {
        T::all().position(|m| m == member).map_or(0, |i| 1 << i)
    }

    /// Whether `member` is in the set.
    pub fn contains(self, member: T) -> bool {
        self.0 & NameSet::bit(member) != 0
    }

    /// How many members the set holds.
    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Its members, in list order.
    pub fn members(self) -> impl Iterator<Item = T> {
        T::all().filter(move |&m| self.contains(m))
    }
}

// Derived, these would ask `T` for the same traits; the set is only its bits.
impl<T> Clone for NameSet<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for NameSet<T> {}

impl<T> PartialEq for NameSet<T> {
    fn eq(&self, other: &Self) -> bool {
        self.0 == other.0
    }
}

impl<T> Eq for NameSet<T> {}

impl<T: Named> FromIterator<T> for NameSet<T> {
    fn from_iter<I: IntoIterator<Item = T>>(iter: I) -> Self {
        NameSet(
            iter.into_iter().fold(0, |m, x| m | NameSet::bit(x)),
            PhantomData,
        )
    }
}

impl<T: Named> fmt::Debug for NameSet<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.members().map(T::name)).finish()
    }
}

impl<T: Named> Serialize for NameSet<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.members().map(T::name))
    }
}

impl<'de, T: Named> Deserialize<'de> for NameSet<T> {
    /// A TOML list of names, or one string of comma-separated names (as `--set KEY=A,B`
    /// may pass them; an empty string is no name).
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Names {
            List(Vec<String>),
            One(String),
        }
        let names = match Names::deserialize(d)? {
            Names::List(v) => v,
            Names::One(s) if s.trim().is_empty() => Vec::new(),
            Names::One(s) => s.split(',').map(|n| n.trim().to_owned()).collect(),
        };
        names
            .iter()
            .map(|n| T::from_name(n).map_err(serde::de::Error::custom))
            .collect()
    }
}

impl Named for Style {
    fn all() -> impl Iterator<Item = Style> {
        Style::ALL.into_iter()
    }

    fn name(self) -> &'static str {
        Style::name(self)
    }

    fn from_name(name: &str) -> Result<Style, UnknownName> {
        Style::from_name(name).ok_or_else(|| UnknownName::Style(name.to_owned()))
    }
}

// One bit per style.
const _: () = assert!(Style::ALL.len() <= 32);

/// A set of driving styles (the test styles held out of the PCA basis).
pub type StyleSet = NameSet<Style>;

impl NameSet<Style> {
    /// The paper's test styles, LM3 and RM3 ([`Style::is_test_style`]).
    pub fn paper() -> StyleSet {
        Style::ALL
            .into_iter()
            .filter(|s| s.is_test_style())
            .collect()
    }
}

impl Default for NameSet<Style> {
    /// The paper's test styles.
    fn default() -> Self {
        StyleSet::paper()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::LearnerRef;

    #[test]
    fn unknown_names_are_typed_and_say_where_the_names_are() {
        assert_eq!(<Style as Named>::from_name("LM3"), Ok(Style::LM3));
        let e = <Style as Named>::from_name("XX").unwrap_err();
        assert_eq!(e, UnknownName::Style("XX".into()));
        assert_eq!(
            e.to_string(),
            "unknown style \"XX\" (`hwirl styles` lists them)"
        );
        let e = LearnerRef::from_name("nope").unwrap_err();
        assert!(
            matches!(&e, UnknownName::Learner { name, learners }
                if name == "nope" && learners.len() == crate::learn::LEARNERS.len()),
            "{e:?}"
        );
        assert_eq!(
            e.to_string(),
            format!(
                "unknown learner `nope` (learners: {})",
                crate::learn::learner_names()
            )
        );
        assert!(e.to_string().contains("projection, max-margin"), "{e}");
    }
}
