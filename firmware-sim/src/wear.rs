//! Flash wear: the budget of sector erases that upload starts draw from. Every upload
//! start erases the target slot's record sector and the sectors the image needs (up to
//! 112 for the largest image), so a client that starts uploads in a loop would wear the
//! flash out (100 starts of the largest image erase 11,200 sectors). The budget holds
//! [`BUDGET_SECTORS`] (two starts of the largest image at once) and regains one full
//! start's worth ([`SLOT_SECTORS`] + 1 sectors) every [`REFILL_US`]; a start it cannot pay
//! for is refused busy, with the time until it can. Small images cost little: a
//! policy-only start erases 2 sectors.
//!
//! The budget lives in RAM from power-on and survives resets (a reset does not refill
//! it). An SMP image erase is not drawn from it: it skips sectors that read erased, so
//! repeating it wears nothing.

use crate::layout::{ERASE_SIZE, SLOT_SECTORS};

/// Sectors of one start of the largest image: its slot's record sector and image sectors.
const FULL_START: u64 = SLOT_SECTORS as u64 + 1;

/// The most the budget holds, in sectors: two starts of the largest image.
pub const BUDGET_SECTORS: u64 = 2 * FULL_START;

/// The time in which the budget regains one start of the largest image (10 s).
pub const REFILL_US: u64 = 10_000_000;

/// The sectors an upload start of a `len`-byte image erases.
pub const fn start_sectors(len: u32) -> u64 {
    (len as u64).div_ceil(ERASE_SIZE as u64).saturating_add(1)
}

/// The erase budget (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EraseBudget {
    /// What is available, in sector-periods: a sector costs [`REFILL_US`] of them, and
    /// each microsecond brings back [`FULL_START`] (exact in integers: nothing is lost to
    /// rounding however often it is asked).
    credit: u64,
    /// When the budget was last brought up to date.
    at_us: u64,
}

impl Default for EraseBudget {
    fn default() -> Self {
        EraseBudget::new()
    }
}

impl EraseBudget {
    /// A full budget.
    pub const fn new() -> EraseBudget {
        EraseBudget {
            credit: BUDGET_SECTORS * REFILL_US,
            at_us: 0,
        }
    }

    /// Pay for erasing `sectors` at `now_us`, or say how many microseconds until the
    /// budget can (nothing is paid then).
    ///
    /// # Errors
    /// The microseconds to wait.
    pub fn take(&mut self, sectors: u64, now_us: u64) -> Result<(), u64> {
        let elapsed = now_us.saturating_sub(self.at_us);
        self.credit = self
            .credit
            .saturating_add(elapsed.saturating_mul(FULL_START))
            .min(BUDGET_SECTORS * REFILL_US);
        self.at_us = self.at_us.max(now_us);
        let need = sectors.saturating_mul(REFILL_US);
        match self.credit.checked_sub(need) {
            Some(left) => {
                self.credit = left;
                Ok(())
            }
            None => Err(need.saturating_sub(self.credit).div_ceil(FULL_START)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_full_starts_at_once_then_one_per_refill_and_small_ones_cost_little() {
        let mut b = EraseBudget::new();
        let full = start_sectors(SLOT_SECTORS as u32 * ERASE_SIZE as u32);
        assert_eq!(full, 112);
        assert_eq!(start_sectors(1_788), 2);
        assert_eq!(b.take(full, 1_000), Ok(()));
        assert_eq!(b.take(full, 2_000), Ok(()));
        let wait = b.take(full, 3_000).unwrap_err();
        assert!((9_990_000..=REFILL_US).contains(&wait), "{wait}");
        // Half a refill later: still short by half.
        let wait = b.take(full, 3_000 + REFILL_US / 2).unwrap_err();
        assert!(wait.abs_diff(REFILL_US / 2) <= 2_000, "{wait}");
        assert_eq!(b.take(full, 3_000 + REFILL_US), Ok(()));
        // Empty again; a small start waits only for its two sectors.
        let wait = b.take(2, 3_000 + REFILL_US).unwrap_err();
        assert!(wait <= 2 * REFILL_US / full + 1, "{wait}");
    }
}
