//! The arithmetic of a backup: the expected next values of a traffic configuration, their
//! discounting, the best action of a state, and the plan's scale (see the [planner
//! docs](super)).
//!
//! The sweep runs [`Planner::backup`] 1,000 times a sweep, so it is written for the
//! instruction count: the successors and the classes of the distances come from the
//! compile-time table [`SWEEP`](super::order::SWEEP), the traffic's weights were multiplied
//! out once per plan ([`Weights`]), and every loop runs over fixed-size arrays, so the only
//! bounds checks left are one per successor row. The tests keep the direct form of the
//! same arithmetic (`Planner::expected`, from the per-lane outcomes) as the reference a
//! sweep must equal bit for bit.

use super::Planner;
use super::order::{Backup, EDGE, MIDDLE};
use crate::highway::{ACTIONS, Action, LANES, RoadLane, TrafficModel};
#[cfg(test)]
use crate::highway::{ARRIVAL, GRIDS, NO_CAR, ROAD_LANES};

/// Probability one in Q16.
pub(super) const PROB_ONE: u64 = 1 << 16;

/// The discount one in Q32.
pub(super) const GAMMA_ONE: u64 = 1 << 32;

/// The values of a configuration missing from the buffers (never read: every index of
/// [`SWEEP`](super::order::SWEEP) is in range).
const NO_ROW: [i32; LANES] = [0; LANES];

/// A plan's traffic as the weights of a backup, by the classes of the distances
/// ([`EDGE`], [`MIDDLE`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Weights {
    /// Per road lane: the Q16 probability of the first outcome of an [`EDGE`] distance
    /// (the arrival probability) and of a [`MIDDLE`] one (the closing probability).
    #[cfg(test)]
    lanes: [[u32; 2]; ROAD_LANES],
    /// Lane 1: the Q16 probabilities of the first and second outcome, by class of `d1`.
    first: [[i64; 2]; 2],
    /// Lanes 2 and 3: the Q32 weights of the outcome pairs in the order of
    /// [`Backup::from`], by `2 class(d2) + class(d3)`.
    pairs: [[i64; 4]; 4],
}

impl Weights {
    /// The weights of `traffic`, its probabilities rounded to Q16.
    pub(super) fn new(traffic: &TrafficModel) -> Weights {
        let lanes = RoadLane::ALL.map(|k| {
            let t = traffic.lane(k);
            [q16(t.arrival), q16(t.closing)]
        });
        // The two outcomes' Q16 probabilities of lane k for a distance of class c.
        let outcomes = |k: usize, c: u8| -> [u64; 2] {
            let p = lanes
                .get(k)
                .and_then(|l| l.get(usize::from(c)))
                .copied()
                .map_or(0, u64::from);
            [p, PROB_ONE.saturating_sub(p)]
        };
        let first = [EDGE, MIDDLE].map(|c| outcomes(0, c).map(|p| p as i64));
        let mut pairs = [[0i64; 4]; 4];
        for (i, slot) in pairs.iter_mut().enumerate() {
            let [a2, b2] = outcomes(1, if i / 2 == 0 { EDGE } else { MIDDLE });
            let [a3, b3] = outcomes(2, if i % 2 == 0 { EDGE } else { MIDDLE });
            // Each product is at most 2^32: exact (no saturation) and exact in i64.
            *slot =
                [(a2, a3), (a2, b3), (b2, a3), (b2, b3)].map(|(x, y)| x.saturating_mul(y) as i64);
        }
        Weights {
            #[cfg(test)]
            lanes,
            first,
            pairs,
        }
    }

    /// The Q16 probability of the first outcome of a distance of class `class` in road
    /// lane `k` (index 0..3).
    #[cfg(test)]
    fn first_outcome(&self, k: usize, class: u8) -> u32 {
        self.lanes
            .get(k)
            .and_then(|l| l.get(usize::from(class)))
            .copied()
            .unwrap_or(0)
    }
}

impl Planner {
    /// `round(gamma W(a, t))` for every target lane `a` of the configuration `t` of
    /// `backup`: the discounted expected next value. `row(r)` gives the previous sweep's
    /// values (one per lane) of the successor `r` of [`Backup::from`].
    // The ranges of the module docs: |value| < 2^31 and the weights of a sum add up to
    // 2^32 (or 2^16), so every product and partial sum is below 2^63.
    #[allow(clippy::arithmetic_side_effects)]
    #[inline(always)]
    pub(super) fn backup<'s>(
        &self,
        backup: &Backup,
        row: impl Fn(u16) -> Option<&'s [i32; LANES]>,
    ) -> [i64; LANES] {
        // The masks keep the indices in range without a check (the classes are 0 or 1).
        let first = match self.weights.first {
            [edge, middle] => {
                if backup.class1 & 1 == 0 {
                    edge
                } else {
                    middle
                }
            }
        };
        let pairs = match self.weights.pairs {
            [ee, em, me, mm] => match backup.class23 & 3 {
                0 => ee,
                1 => em,
                2 => me,
                _ => mm,
            },
        };
        let mut sum = [0i64; LANES];
        for (&p1, from) in first.iter().zip(&backup.from) {
            let mut x = [0i64; LANES];
            for (&q, &r) in pairs.iter().zip(from) {
                let values = row(r).unwrap_or(&NO_ROW);
                for (xl, &v) in x.iter_mut().zip(values) {
                    *xl += q * i64::from(v);
                }
            }
            for (sl, xl) in sum.iter_mut().zip(x) {
                *sl += p1 * round_shift(xl, 32);
            }
        }
        self.discounted(&sum.map(|x| round_shift(x, 16)))
    }

    /// `W(a, t)` for every target lane `a`, in the direct form: the expected next value
    /// from each lane's two outcomes. `source(t')` gives the previous sweep's values of
    /// configuration `t'` (one per lane). The tests' reference for [`Planner::backup`].
    #[cfg(test)]
    #[allow(clippy::arithmetic_side_effects)]
    pub(super) fn expected<'s>(
        &self,
        t: usize,
        source: impl Fn(usize) -> Option<&'s [i32; LANES]>,
    ) -> [i64; LANES] {
        let d = super::order::DIGITS
            .get(t)
            .copied()
            .unwrap_or([0; ROAD_LANES]);
        let [o1, o2, o3] = [0, 1, 2].map(|k| {
            let digit = u16::from(d.get(k).copied().unwrap_or(0));
            let (a, class, b) = if digit == 0 || digit == u16::from(NO_CAR) {
                (u16::from(ARRIVAL), EDGE, u16::from(NO_CAR))
            } else {
                (digit - 1, MIDDLE, digit)
            };
            let p = self.weights.first_outcome(k, class);
            [(a, p), (b, (PROB_ONE as u32) - p)]
        });
        // The (d2, d3) outcomes with their Q32 weights, and where each of the eight
        // successors' values are (d1 outcome major), resolved once for the five lanes.
        let mut q23 = [(0usize, 0u64); 4];
        for (slot, (&(n2, p2), &(n3, p3))) in q23.iter_mut().zip(
            o2.iter()
                .flat_map(|x| core::iter::repeat_n(x, 2))
                .zip(o3.iter().cycle()),
        ) {
            *slot = (
                usize::from(n2) * GRIDS + usize::from(n3),
                u64::from(p2) * u64::from(p3),
            );
        }
        let mut sum = [0i64; LANES];
        for &(n1, p1) in &o1 {
            let base = usize::from(n1) * GRIDS * GRIDS;
            let mut x = [0i64; LANES];
            for &(n23, q) in &q23 {
                let values = source(base + n23).copied().unwrap_or([0; LANES]);
                for (xl, v) in x.iter_mut().zip(values) {
                    *xl += q as i64 * i64::from(v);
                }
            }
            for (sl, xl) in sum.iter_mut().zip(x) {
                *sl += i64::from(p1) * round_shift(xl, 32);
            }
        }
        sum.map(|x| round_shift(x, 16))
    }

    /// `round(gamma W(a, t))` for every target lane `a`.
    // |w| <= cap < 2^31 and gamma < 2^32: each product is below 2^63.
    #[allow(clippy::arithmetic_side_effects)]
    #[inline(always)]
    pub(super) fn discounted(&self, w: &[i64; LANES]) -> [i64; LANES] {
        w.map(|x| round_shift(self.gamma as i64 * x, 32))
    }

    /// The best backed-up value of a state whose raw rewards are `raw` (one per action),
    /// with `g` from [`Planner::discounted`], and its action (ties to the lowest).
    // |raw| <= raw_bound, so |raw 2^shift| fits an i64 (module docs).
    #[allow(clippy::arithmetic_side_effects)]
    #[inline(always)]
    pub(super) fn best(&self, raw: &[i64; ACTIONS], g: &[i64; LANES]) -> (i64, Action) {
        if self.right_shift == 0 {
            // Rewards scaled up (the reward sections): no rounding.
            self.best_by(raw, g, |raw| raw * self.multiplier)
        } else {
            self.best_by(raw, g, |raw| (raw + self.half) >> self.right_shift)
        }
    }

    /// [`Planner::best`] with the rewards' scaling `scale` (`x 2^shift`, rounded).
    // |r| <= cap - gamma cap - 1 (module docs): no sum overflows.
    #[allow(clippy::arithmetic_side_effects)]
    #[inline(always)]
    pub(super) fn best_by(
        &self,
        raw: &[i64; ACTIONS],
        g: &[i64; LANES],
        scale: impl Fn(i64) -> i64,
    ) -> (i64, Action) {
        let mut best = (i64::MIN, Action::ALL[0]);
        for ((&action, &raw), &ga) in Action::ALL.iter().zip(raw).zip(g) {
            let q = scale(raw) + ga;
            if q > best.0 {
                best = (q, action);
            }
        }
        best
    }
}

/// The largest `shift` in `-48..=24` for which `cap = ceil((B 2^shift + 1) 2^32 / (2^32 -
/// gamma))` fits an `i32` (with `B` the raw bound, rounded up after a right shift), and
/// that cap.
pub(super) fn scale_for(raw_bound: i64, one_minus_gamma: u64) -> (i32, i64) {
    let limit = u128::from(i32::MAX.unsigned_abs());
    let cap_of = |shift: i32| -> u128 {
        let b = u128::from(raw_bound.unsigned_abs());
        let r = if shift >= 0 {
            b << shift.unsigned_abs()
        } else {
            (b >> shift.unsigned_abs()).saturating_add(1)
        };
        let num = r.saturating_add(1).saturating_mul(u128::from(GAMMA_ONE));
        num.div_ceil(u128::from(one_minus_gamma.max(1)))
    };
    let mut shift = 24;
    while shift > -48 && cap_of(shift) > limit {
        shift = shift.saturating_sub(1);
    }
    let cap = i64::try_from(cap_of(shift).min(limit)).unwrap_or(i64::from(i32::MAX));
    (shift, cap)
}

/// A probability in `(0, 1]` as Q16, `0..=2^16`.
fn q16(p: f64) -> u32 {
    ((p * PROB_ONE as f64 + 0.5) as u32).min(PROB_ONE as u32)
}

/// `x / 2^n` rounded to the nearest integer, halves up (`1 <= n <= 62`, `|x| < 2^63 -
/// 2^(n-1)`).
#[allow(clippy::arithmetic_side_effects)]
#[inline(always)]
const fn round_shift(x: i64, n: u32) -> i64 {
    (x + (1 << (n - 1))) >> n
}
