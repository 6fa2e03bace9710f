//! From metres to the highway's grid distances: the one quantizer of continuous gaps.
//!
//! The highway's [`State`] knows, for each road lane, the grid distance `0..=9` to the
//! closest car ahead. A real road (a vehicle log, a simulator such as highway-env, the
//! vehicle's own sensors) measures a *gap* in metres instead. [`GapGrid`] maps one to the
//! other, so that the host reading logs and the firmware reading sensors quantize alike.
//!
//! # The gap
//!
//! For a road lane, the gap is the longitudinal distance in metres from the ego's front
//! bumper to the rear bumper of the closest vehicle in that lane whose front is ahead of the
//! ego's rear. A vehicle alongside the ego (the two overlap) has a gap `<= 0`; `None` means
//! no such vehicle is measured.
//!
//! # The grid
//!
//! With cell length `c` and range `R` (metres):
//!
//! | gap `g` | distance |
//! | --- | --- |
//! | `g <= 0` (alongside) | 0 (in the ego's own lane: a collision, as on the grid) |
//! | `0 < g < R` | `1 + floor(g / c)`, at most 8 ([`ARRIVAL`]) |
//! | `g >= R`, `None` or NaN | 9 ([`NO_CAR`]: no car within sight) |
//!
//! So the cell boundaries are `k c` (a gap of exactly `c` is distance 2) and a car that
//! comes into sight at the range is at distance 8 when `R <= 8 c`, as an arriving car is on
//! the grid. [`GapGrid::DEFAULT`] uses 10 m cells and an 80 m range.
//!
//! ```
//! use hwirl_core::gap::GapGrid;
//! use hwirl_core::highway::{Lane, State};
//!
//! let grid = GapGrid::DEFAULT;
//! assert_eq!(grid.distance(Some(-1.0)), 0); // alongside
//! assert_eq!(grid.distance(Some(0.5)), 1);
//! assert_eq!(grid.distance(Some(10.0)), 2); // a boundary belongs to the farther cell
//! assert_eq!(grid.distance(Some(79.9)), 8);
//! assert_eq!(grid.distance(Some(80.0)), 9); // at the range: out of sight
//! assert_eq!(grid.distance(None), 9);
//! let s = grid.state(Lane::Middle, [Some(35.0), None, Some(-2.0)]);
//! assert_eq!(s, State::new(Lane::Middle, [4, 9, 0]).unwrap());
//! ```

use core::fmt;

use crate::highway::{ARRIVAL, Lane, NO_CAR, PerRoadLane, State};

/// A cell length and a range in metres: how gaps become grid distances (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GapGrid {
    cell_m: f32,
    range_m: f32,
}

/// Why a [`GapGrid`] was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GapGridError {
    /// The cell length is not a finite number above zero.
    Cell(f32),
    /// The range is not a finite number above zero.
    Range(f32),
}

impl fmt::Display for GapGridError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GapGridError::Cell(c) => {
                write!(f, "cell length {c} m: must be a finite number above 0")
            }
            GapGridError::Range(r) => {
                write!(f, "range {r} m: must be a finite number above 0")
            }
        }
    }
}

impl core::error::Error for GapGridError {}

impl GapGrid {
    /// 10 m cells and an 80 m range: distances 1..=8 are the eight cells in sight.
    pub const DEFAULT: GapGrid = GapGrid {
        cell_m: 10.0,
        range_m: 80.0,
    };

    /// A grid of `cell_m`-metre cells seeing `range_m` metres ahead. Both must be finite
    /// and above zero. A range beyond 8 cells is allowed: the gaps past the eighth cell are
    /// then all distance 8.
    pub fn new(cell_m: f32, range_m: f32) -> Result<GapGrid, GapGridError> {
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(GapGridError::Cell(cell_m));
        }
        if !(range_m.is_finite() && range_m > 0.0) {
            return Err(GapGridError::Range(range_m));
        }
        Ok(GapGrid { cell_m, range_m })
    }

    /// The cell length in metres.
    pub const fn cell_m(&self) -> f32 {
        self.cell_m
    }

    /// The range in metres.
    pub const fn range_m(&self) -> f32 {
        self.range_m
    }

    /// The grid distance `0..=9` of one lane's gap (module docs; `None` and NaN: no car).
    pub fn distance(&self, gap_m: Option<f32>) -> u8 {
        let Some(g) = gap_m else { return NO_CAR };
        if g.is_nan() || g >= self.range_m {
            return NO_CAR;
        }
        if g <= 0.0 {
            return 0;
        }
        // 0 < g < range and both are finite, so the quotient is finite and non-negative;
        // `as` truncates it (floor, for a non-negative number) and saturates at u32::MAX.
        let cells = (g / self.cell_m) as u32;
        if cells >= u32::from(ARRIVAL) {
            ARRIVAL
        } else {
            // cells < 8: the sum is at most 8.
            (cells as u8).saturating_add(1)
        }
    }

    /// The highway state of an ego in `lane` measuring these gaps in road lanes 1, 2, 3.
    pub fn state(&self, lane: Lane, gaps_m: PerRoadLane<Option<f32>>) -> State {
        State::clamped(lane, gaps_m.map(|g| self.distance(g)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::string::ToString;

    #[test]
    fn a_boundary_belongs_to_the_farther_cell() {
        let grid = GapGrid::new(7.5, 60.0).unwrap();
        for k in 1..8u8 {
            let edge = 7.5 * f32::from(k);
            assert_eq!(grid.distance(Some(edge)), k + 1, "gap {edge}");
            let below = f32::from_bits(edge.to_bits() - 1);
            assert_eq!(grid.distance(Some(below)), k, "gap {below}");
        }
        assert_eq!(grid.distance(Some(0.0)), 0);
        assert_eq!(grid.distance(Some(f32::from_bits(1))), 1);
        assert_eq!(grid.distance(Some(f32::from_bits(60f32.to_bits() - 1))), 8);
        assert_eq!(grid.distance(Some(60.0)), 9);
        assert_eq!(grid.distance(Some(f32::INFINITY)), 9);
        assert_eq!(grid.distance(Some(f32::NEG_INFINITY)), 0);
        assert_eq!(grid.distance(Some(f32::NAN)), 9);
    }

    #[test]
    fn a_range_beyond_eight_cells_saturates_at_arrival() {
        let grid = GapGrid::new(1.0, 1.0e9).unwrap();
        assert_eq!(grid.distance(Some(8.0)), 8);
        assert_eq!(grid.distance(Some(5.0e8)), 8);
        assert_eq!(grid.distance(Some(1.0e9)), 9);
    }

    #[test]
    fn bad_grids_are_refused() {
        for c in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert!(
                matches!(GapGrid::new(c, 10.0), Err(GapGridError::Cell(x)) if x.to_bits() == c.to_bits())
            );
        }
        assert!(matches!(
            GapGrid::new(1.0, f32::NAN),
            Err(GapGridError::Range(r)) if r.is_nan()
        ));
        assert_eq!(
            GapGrid::new(1.0, 0.0).unwrap_err().to_string(),
            "range 0 m: must be a finite number above 0"
        );
    }

    proptest! {
        /// Monotone in the gap, 0 exactly when alongside, 9 exactly out of range, and the
        /// distance's cell holds the gap.
        #[test]
        fn distances_are_the_cells_that_hold_the_gaps(
            cell in 0.01f32..100.0, cells in 0.1f32..20.0, g in -50.0f32..2000.0, h in -50.0f32..2000.0,
        ) {
            let range = cell * cells;
            let grid = GapGrid::new(cell, range).unwrap();
            let (dg, dh) = (grid.distance(Some(g)), grid.distance(Some(h)));
            if g <= h { prop_assert!(dg <= dh); }
            prop_assert_eq!(dg == 0, g <= 0.0);
            prop_assert_eq!(dg == 9, g >= range);
            if (1..8).contains(&dg) {
                let (lo, hi) = (cell * f32::from(dg - 1), cell * f32::from(dg));
                // Within one rounding of the quotient.
                prop_assert!(g >= lo * (1.0 - 1e-6) && g < hi * (1.0 + 1e-6), "{g} in [{lo}, {hi})");
            }
        }
    }
}
