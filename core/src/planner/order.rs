//! The sweep's visiting order and the tables it reads (all computed at compile time): see
//! the [planner docs](super).

use super::{SAVED_CONFIGS, TRAFFIC_CONFIGS};
#[cfg(test)]
use crate::highway::ROAD_LANES;
use crate::highway::{ARRIVAL, GRIDS, NO_CAR};

/// The visiting order of one distance within a sweep (see the [module docs](self)).
pub(super) const ORDER: [u8; GRIDS] = [0, 9, 8, 7, 6, 5, 4, 3, 2, 1];

/// Marks a configuration without a distance 0 in [`SAVED_RANK`].
pub(super) const NOT_SAVED: u16 = u16::MAX;

/// Whether configuration `t` has a distance 0.
pub(super) const fn has_zero(t: usize) -> bool {
    t.is_multiple_of(GRIDS) || (t / GRIDS).is_multiple_of(GRIDS) || t / (GRIDS * GRIDS) == 0
}

// Compile time: an index out of bounds is a build error, not a run-time panic.
#[allow(clippy::indexing_slicing, clippy::arithmetic_side_effects)]
const fn saved_tables() -> ([u16; TRAFFIC_CONFIGS], [u16; SAVED_CONFIGS]) {
    let mut rank = [NOT_SAVED; TRAFFIC_CONFIGS];
    let mut config = [0u16; SAVED_CONFIGS];
    let mut t = 0;
    let mut r = 0;
    while t < TRAFFIC_CONFIGS {
        if has_zero(t) {
            rank[t] = r as u16;
            config[r] = t as u16;
            r += 1;
        }
        t += 1;
    }
    assert!(r == SAVED_CONFIGS);
    (rank, config)
}

const SAVED: ([u16; TRAFFIC_CONFIGS], [u16; SAVED_CONFIGS]) = saved_tables();

// Compile time: an index out of bounds is a build error, not a run-time panic.
#[allow(clippy::indexing_slicing, clippy::arithmetic_side_effects)]
const fn visit_table() -> [u16; TRAFFIC_CONFIGS] {
    let mut out = [0u16; TRAFFIC_CONFIGS];
    let mut k = 0;
    while k < TRAFFIC_CONFIGS {
        let d1 = ORDER[k / (GRIDS * GRIDS)] as usize;
        let d2 = ORDER[(k / GRIDS) % GRIDS] as usize;
        let d3 = ORDER[k % GRIDS] as usize;
        out[k] = (d1 * GRIDS * GRIDS + d2 * GRIDS + d3) as u16;
        k += 1;
    }
    out
}

// Compile time, as above.
#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::arithmetic_side_effects)]
const fn digit_table() -> [[u8; ROAD_LANES]; TRAFFIC_CONFIGS] {
    let mut out = [[0u8; ROAD_LANES]; TRAFFIC_CONFIGS];
    let mut t = 0;
    while t < TRAFFIC_CONFIGS {
        out[t] = [
            (t / (GRIDS * GRIDS)) as u8,
            ((t / GRIDS) % GRIDS) as u8,
            (t % GRIDS) as u8,
        ];
        t += 1;
    }
    out
}

/// The class of a distance: [`EDGE`] for 0 and 9 (next 8 with the arrival probability,
/// else 9), [`MIDDLE`] for `1..=8` (next `d - 1` with the closing probability, else `d`).
pub(super) const EDGE: u8 = 0;
/// See [`EDGE`].
pub(super) const MIDDLE: u8 = 1;

/// One backup of a sweep, resolved at compile time: the configuration, its eight
/// successors, where its new values go, and the classes of its three distances.
#[derive(Clone, Copy, Debug)]
pub(super) struct Backup {
    /// The traffic configuration `t`.
    pub(super) config: u16,
    /// The successors `t'`, by the `d1` outcome (first, second), then the `(d2, d3)`
    /// outcomes `(first, first), (first, second), (second, first), (second, second)`.
    pub(super) from: [[u16; 4]; 2],
    /// For a configuration with a distance 0, its rank among [`SAVED_CONFIG`]: its new
    /// values are held there until the sweep ends; else [`NOT_SAVED`].
    pub(super) held: u16,
    /// The class of `d1`, [`EDGE`] or [`MIDDLE`].
    pub(super) class1: u8,
    /// `2 class(d2) + class(d3)`.
    pub(super) class23: u8,
}

/// The position of configuration `t` in the visiting order (the inverse of
/// [`SWEEP`]'s `config`).
#[allow(clippy::arithmetic_side_effects)]
pub(super) const fn position(t: usize) -> usize {
    // ORDER puts 0 first and d in 1..=9 at 10 - d.
    const fn of(d: usize) -> usize {
        if d == 0 { 0 } else { GRIDS - d }
    }
    let t = t % TRAFFIC_CONFIGS;
    of(t / (GRIDS * GRIDS)) * GRIDS * GRIDS + of((t / GRIDS) % GRIDS) * GRIDS + of(t % GRIDS)
}

/// The two next distances of distance `d`: the first with the arrival or closing
/// probability.
const fn next_distances(d: usize) -> [usize; 2] {
    if d == 0 || d == NO_CAR as usize {
        [ARRIVAL as usize, NO_CAR as usize]
    } else {
        [d.saturating_sub(1), d]
    }
}

const fn class_of(d: usize) -> u8 {
    if d == 0 || d == NO_CAR as usize {
        EDGE
    } else {
        MIDDLE
    }
}

// Compile time, as above.
#[allow(clippy::indexing_slicing, clippy::arithmetic_side_effects)]
const fn sweep_table() -> [Backup; TRAFFIC_CONFIGS] {
    let visit = visit_table();
    let (rank, _) = saved_tables();
    let mut out = [Backup {
        config: 0,
        from: [[0; 4]; 2],
        held: NOT_SAVED,
        class1: 0,
        class23: 0,
    }; TRAFFIC_CONFIGS];
    let mut k = 0;
    while k < TRAFFIC_CONFIGS {
        let t = visit[k] as usize;
        let (d1, d2, d3) = (t / (GRIDS * GRIDS), (t / GRIDS) % GRIDS, t % GRIDS);
        let (n1, n2, n3) = (next_distances(d1), next_distances(d2), next_distances(d3));
        let mut from = [[0u16; 4]; 2];
        let mut j = 0;
        while j < 8 {
            from[j / 4][j % 4] =
                (n1[j / 4] * GRIDS * GRIDS + n2[(j / 2) % 2] * GRIDS + n3[j % 2]) as u16;
            j += 1;
        }
        out[k] = Backup {
            config: t as u16,
            from,
            held: rank[t],
            class1: class_of(d1),
            class23: 2 * class_of(d2) + class_of(d3),
        };
        k += 1;
    }
    out
}

// 22 bytes a backup: 22,000 bytes of read-only data (the planner docs' memory).
const _: () = assert!(core::mem::size_of::<Backup>() == 22);

/// The backups of a sweep in the visiting order.
pub(super) static SWEEP: [Backup; TRAFFIC_CONFIGS] = sweep_table();
/// The distances `(d1, d2, d3)` of each configuration (the tests' reference sweep).
#[cfg(test)]
pub(super) static DIGITS: [[u8; ROAD_LANES]; TRAFFIC_CONFIGS] = digit_table();
/// The position of configuration `t` among the saved ones, or [`NOT_SAVED`].
#[cfg(test)]
pub(super) static SAVED_RANK: [u16; TRAFFIC_CONFIGS] = SAVED.0;
/// The saved configurations in increasing order.
pub(super) static SAVED_CONFIG: [u16; SAVED_CONFIGS] = SAVED.1;
