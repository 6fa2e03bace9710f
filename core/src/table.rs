//! The policy table: one action per state, packed ten actions to three bytes.
//!
//! A policy of the highway MDP is 5000 actions of 5 values each, `5000 x log2 5 = 11,610`
//! bits or 1,452 bytes at the information limit. Ten actions make one base-5 number below
//! `5^10 = 9,765,625 < 2^24`, so each group of ten consecutive states fits in three bytes:
//! 500 groups, [`POLICY_LEN`] = 1,500 bytes (3% above the limit, against 15% for three
//! actions per byte).
//!
//! Group `g` holds states `10g .. 10g + 9` as the little-endian 24-bit number
//! `v = a(10g) + 5 a(10g+1) + 25 a(10g+2) + ... + 5^9 a(10g+9)`, so the action of state `s` is
//! `(v / 5^(s mod 10)) mod 5` with `v` read at byte `3 (s div 10)`: a load, a division by a
//! table entry and a remainder, no loop over the table.
//!
//! [`PolicyTable::new`] checks every group once (`v < 5^10`, so every digit is an action);
//! after that [`PolicyTable::action`] is total: no panic, no `Option`.
//!
//! ```
//! use hwirl_core::highway::{Action, Lane, State};
//! use hwirl_core::style::{Policy, Style};
//! use hwirl_core::table::{POLICY_LEN, PackedPolicy, PolicyTable};
//!
//! let packed = PackedPolicy::from_policy(&Style::LM3);
//! assert_eq!(packed.as_bytes().len(), POLICY_LEN);
//! let table = PolicyTable::new(packed.as_bytes()).unwrap();
//! let s = State::new(Lane::Left, [2, 9, 9]).unwrap();
//! assert_eq!(table.action(s), Action::steer_to(Lane::OffRoadLeft));
//! assert!(State::all().all(|s| table.action(s) == Style::LM3.action(s)));
//! ```

use core::fmt;

use crate::highway::{ACTIONS, Action, Lane, STATES, State};
use crate::style::Policy;

/// Actions per packed group.
pub const ACTIONS_PER_GROUP: usize = 10;
/// Bytes per packed group (a little-endian 24-bit number).
pub const BYTES_PER_GROUP: usize = 3;
/// Number of packed groups: 500.
pub const GROUPS: usize = STATES / ACTIONS_PER_GROUP;
/// Size of a packed policy in bytes: 1,500.
pub const POLICY_LEN: usize = GROUPS * BYTES_PER_GROUP;

/// `5^j` for `j = 0..10`: the place values of the digits of a group.
const POW5: [u32; ACTIONS_PER_GROUP] = [
    1, 5, 25, 125, 625, 3_125, 15_625, 78_125, 390_625, 1_953_125,
];

/// `5^10`: every valid group is below it.
const GROUP_LIMIT: u32 = 9_765_625;

// The layout is only right if these hold; checked when the crate compiles.
const _: () = {
    assert!(STATES.is_multiple_of(ACTIONS_PER_GROUP));
    assert!(ACTIONS == 5);
    // Compile time: a wrong entry is a build error, not a run-time panic.
    #[allow(clippy::indexing_slicing, clippy::arithmetic_side_effects)]
    let mut j = 1;
    #[allow(clippy::indexing_slicing, clippy::arithmetic_side_effects)]
    while j < ACTIONS_PER_GROUP {
        assert!(POW5[j] == POW5[j - 1] * 5);
        j += 1;
    }
    assert!(GROUP_LIMIT == POW5[ACTIONS_PER_GROUP - 1] * 5);
    assert!(GROUP_LIMIT <= 1 << (8 * BYTES_PER_GROUP));
    assert!(POLICY_LEN == 1_500);
};

/// Why bytes are not a packed policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum PolicyError {
    /// The table is not exactly [`POLICY_LEN`] bytes long.
    Length {
        /// The length found.
        found: usize,
    },
    /// A group encodes a number of `5^10` or more, so one of its digits (the action of
    /// state `10 * group + 9`) is not an action.
    Group {
        /// The group's index (`0..500`); it holds states `10 * group .. 10 * group + 9`.
        group: u16,
    },
}

impl core::error::Error for PolicyError {}

impl fmt::Display for PolicyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PolicyError::Length { found } => {
                write!(f, "policy table is {found} bytes, expected {POLICY_LEN}")
            }
            PolicyError::Group { group } => write!(
                f,
                "policy group {group} (states {}..={}) encodes an action outside 0..{}",
                u32::from(group).saturating_mul(ACTIONS_PER_GROUP as u32),
                u32::from(group)
                    .saturating_mul(ACTIONS_PER_GROUP as u32)
                    .saturating_add((ACTIONS_PER_GROUP as u32).saturating_sub(1)),
                ACTIONS
            ),
        }
    }
}

/// The action with digit `digit` (`0..5`); digits above 4 only arise from unchecked
/// bytes, which [`PolicyTable::new`] refuses, and map to lane 4.
const fn digit_action(digit: u32) -> Action {
    Action::steer_to(match digit {
        0 => Lane::OffRoadLeft,
        1 => Lane::Left,
        2 => Lane::Middle,
        3 => Lane::Right,
        _ => Lane::OffRoadRight,
    })
}

/// The 24-bit number of a group.
const fn group_value(g: [u8; BYTES_PER_GROUP]) -> u32 {
    u32::from_le_bytes([g[0], g[1], g[2], 0])
}

/// A checked, borrowed packed policy: the policy section of an image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PolicyTable<'a> {
    groups: &'a [[u8; BYTES_PER_GROUP]; GROUPS],
}

impl<'a> PolicyTable<'a> {
    /// Check `bytes` (exactly [`POLICY_LEN`] bytes, every group below `5^10`) and borrow
    /// them as a table.
    pub fn new(bytes: &'a [u8]) -> Result<PolicyTable<'a>, PolicyError> {
        let (chunks, _) = bytes.as_chunks::<BYTES_PER_GROUP>();
        let groups: &[[u8; BYTES_PER_GROUP]; GROUPS] = chunks
            .try_into()
            .ok()
            .filter(|_| bytes.len() == POLICY_LEN)
            .ok_or(PolicyError::Length { found: bytes.len() })?;
        for (group, &g) in (0u16..).zip(groups.iter()) {
            if group_value(g) >= GROUP_LIMIT {
                return Err(PolicyError::Group { group });
            }
        }
        Ok(PolicyTable { groups })
    }

    /// The action in `state`: O(1), total.
    #[inline]
    pub fn action(&self, state: State) -> Action {
        let i = usize::from(state.index());
        // Constant non-zero divisors: neither can fail nor overflow.
        #[allow(clippy::arithmetic_side_effects)]
        let (g, j) = (i / ACTIONS_PER_GROUP, i % ACTIONS_PER_GROUP);
        // i < 5000, so g < 500 and j < 10: both lookups always hit; the fallbacks only
        // keep the function free of panicking branches.
        let v = group_value(self.groups.get(g).copied().unwrap_or([0; BYTES_PER_GROUP]));
        let place = POW5.get(j).copied().unwrap_or(1);
        // `place` is at least 1 and the divisor 5 is constant: no division by zero.
        #[allow(clippy::arithmetic_side_effects)]
        let digit = (v / place) % ACTIONS as u32;
        digit_action(digit)
    }

    /// The table's bytes, exactly [`POLICY_LEN`] of them.
    pub fn as_bytes(&self) -> &'a [u8] {
        self.groups.as_flattened()
    }

    /// The actions of all 5000 states in state-index order.
    pub fn actions(&self) -> impl Iterator<Item = Action> + '_ {
        State::all().map(|s| self.action(s))
    }

    /// How many states choose each action (lane 0..=4): the lane histogram of the policy.
    pub fn histogram(&self) -> [u32; ACTIONS] {
        let mut h = [0u32; ACTIONS];
        for a in self.actions() {
            if let Some(n) = h.get_mut(usize::from(a.index())) {
                *n = n.saturating_add(1);
            }
        }
        h
    }
}

impl Policy for PolicyTable<'_> {
    fn action(&self, state: State) -> Action {
        PolicyTable::action(self, state)
    }
}

/// An owned packed policy: what the host packs and the image builder writes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PackedPolicy {
    groups: [[u8; BYTES_PER_GROUP]; GROUPS],
}

impl PackedPolicy {
    /// The policy that steers to lane 0 in every state (every group 0), usable in a
    /// `static`: the buffer the on-board planner writes its plans into.
    pub const ZERO: PackedPolicy = PackedPolicy {
        groups: [[0u8; BYTES_PER_GROUP]; GROUPS],
    };

    /// Pack 5000 actions given in state-index order.
    pub fn pack(actions: &[Action; STATES]) -> PackedPolicy {
        let (chunks, _) = actions.as_chunks::<ACTIONS_PER_GROUP>();
        let mut packed = PackedPolicy::ZERO;
        for (g, chunk) in chunks.iter().enumerate() {
            packed.set_group(g, chunk);
        }
        packed
    }

    /// Set the actions of group `g` (states `10g .. 10g + 9`); a `g` of 500 or more is
    /// ignored.
    pub(crate) fn set_group(&mut self, g: usize, actions: &[Action; ACTIONS_PER_GROUP]) {
        // Horner's rule from the highest digit: v < 5^10 < 2^24 throughout.
        let v = actions.iter().rev().fold(0u32, |v, a| {
            v.wrapping_mul(ACTIONS as u32)
                .wrapping_add(u32::from(a.index()))
        });
        let [b0, b1, b2, _] = v.to_le_bytes();
        if let Some(out) = self.groups.get_mut(g) {
            *out = [b0, b1, b2];
        }
    }

    /// Pack the actions `policy` takes in all 5000 states.
    pub fn from_policy<P: Policy + ?Sized>(policy: &P) -> PackedPolicy {
        let mut actions = [Action::steer_to(Lane::Middle); STATES];
        for (slot, s) in actions.iter_mut().zip(State::all()) {
            *slot = policy.action(s);
        }
        PackedPolicy::pack(&actions)
    }

    /// The packed bytes, exactly [`POLICY_LEN`] of them.
    pub fn as_bytes(&self) -> &[u8] {
        self.groups.as_flattened()
    }

    /// The packed policy as a table for lookups.
    pub fn table(&self) -> PolicyTable<'_> {
        // Packing only produces groups below 5^10: no check needed.
        PolicyTable {
            groups: &self.groups,
        }
    }
}

impl Policy for PackedPolicy {
    fn action(&self, state: State) -> Action {
        self.table().action(state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::style::Style;
    use proptest::prelude::*;
    use std::string::ToString;

    fn actions_strategy() -> impl Strategy<Value = std::vec::Vec<u8>> {
        proptest::collection::vec(0u8..5, STATES)
    }

    proptest! {
        #[test]
        fn packing_round_trips_any_policy(raw in actions_strategy()) {
            let mut actions = [Action::steer_to(Lane::Middle); STATES];
            for (a, &r) in actions.iter_mut().zip(&raw) {
                *a = Action::from_index(r).unwrap();
            }
            let packed = PackedPolicy::pack(&actions);
            prop_assert_eq!(packed.as_bytes().len(), POLICY_LEN);
            let table = PolicyTable::new(packed.as_bytes()).unwrap();
            prop_assert_eq!(table, packed.table());
            for s in State::all() {
                prop_assert_eq!(table.action(s), actions[usize::from(s.index())]);
            }
            let h = table.histogram();
            prop_assert_eq!(h.iter().sum::<u32>(), STATES as u32);
        }

        #[test]
        fn arbitrary_bytes_are_a_table_or_an_error(bytes in proptest::collection::vec(any::<u8>(), 0..1600)) {
            match PolicyTable::new(&bytes) {
                Ok(t) => {
                    prop_assert_eq!(t.as_bytes(), &bytes[..]);
                    prop_assert!(t.actions().all(|a| a.index() < 5));
                }
                Err(PolicyError::Length { found }) => prop_assert_eq!(found, bytes.len()),
                Err(PolicyError::Group { group }) => {
                    let g = usize::from(group) * 3;
                    prop_assert!(group_value([bytes[g], bytes[g + 1], bytes[g + 2]]) >= GROUP_LIMIT);
                }
            }
        }
    }

    #[test]
    fn every_style_packs_into_exactly_1500_bytes() {
        for style in Style::ALL {
            let packed = PackedPolicy::from_policy(&style);
            assert_eq!(packed.as_bytes().len(), 1_500);
            assert!(State::all().all(|s| packed.action(s) == style.action(s)));
        }
    }

    #[test]
    fn group_of_5_pow_10_is_refused_and_the_largest_valid_group_accepted() {
        let mut bytes = [0u8; POLICY_LEN];
        let [b0, b1, b2, _] = (GROUP_LIMIT - 1).to_le_bytes();
        bytes[..3].copy_from_slice(&[b0, b1, b2]);
        let t = PolicyTable::new(&bytes).unwrap();
        // 5^10 - 1 is ten digits of 4: states 0..=9 all steer to lane 4.
        for i in 0..10 {
            assert_eq!(t.action(State::from_index(i).unwrap()).index(), 4);
        }
        assert_eq!(t.action(State::from_index(10).unwrap()).index(), 0);
        let [b0, b1, b2, _] = GROUP_LIMIT.to_le_bytes();
        bytes[1497..].copy_from_slice(&[b0, b1, b2]);
        assert_eq!(
            PolicyTable::new(&bytes),
            Err(PolicyError::Group { group: 499 })
        );
        assert_eq!(
            PolicyTable::new(&bytes[..1499]),
            Err(PolicyError::Length { found: 1499 })
        );
        assert_eq!(
            PolicyError::Group { group: 499 }.to_string(),
            "policy group 499 (states 4990..=4999) encodes an action outside 0..5"
        );
    }

    #[test]
    fn packing_is_the_documented_base_5_layout() {
        // State s of group 0 takes action s mod 5: v = sum (j mod 5) 5^j.
        let mut actions = [Action::steer_to(Lane::OffRoadLeft); STATES];
        for (i, a) in actions.iter_mut().enumerate().take(10) {
            *a = Action::from_index((i % 5) as u8).unwrap();
        }
        let packed = PackedPolicy::pack(&actions);
        let v: u32 = (0..10).map(|j| (j % 5) * 5u32.pow(j)).sum();
        assert_eq!(&packed.as_bytes()[..3], &v.to_le_bytes()[..3]);
        assert!(packed.as_bytes()[3..].iter().all(|&b| b == 0));
    }
}
