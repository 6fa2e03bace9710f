//! The sweep's visiting order and the tables it reads (all computed at compile time): see
//! the [planner docs](super).

use super::{SAVED_CONFIGS, TRAFFIC_CONFIGS};
use crate::highway::{GRIDS, ROAD_LANES};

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

/// The configuration at each position of the visiting order.
pub(super) static VISIT: [u16; TRAFFIC_CONFIGS] = visit_table();
/// The distances `(d1, d2, d3)` of each configuration.
pub(super) static DIGITS: [[u8; ROAD_LANES]; TRAFFIC_CONFIGS] = digit_table();
/// The position of configuration `t` among the saved ones, or [`NOT_SAVED`].
pub(super) static SAVED_RANK: [u16; TRAFFIC_CONFIGS] = SAVED.0;
/// The saved configurations in increasing order.
pub(super) static SAVED_CONFIG: [u16; SAVED_CONFIGS] = SAVED.1;
