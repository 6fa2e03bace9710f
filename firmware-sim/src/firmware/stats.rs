//! The firmware's statistics, served over the SMP statistics group (group 2, defined in
//! [`hwirl_core::wire::smp::stats`]; the firmware only fills the values): the drive the
//! control loop reports ([`Firmware::report_drive`]), its on-board re-planning
//! ([`Firmware::report_replan`]), boots, refused uploads, the
//! security counter, and the flash's erases, which [`WearCounter`] counts per sector
//! between the firmware and its flash.

use embedded_storage::nor_flash::{ErrorType, NorFlash, ReadNorFlash};
use hwirl_core::simulator::DriveSummary;
use hwirl_core::wire::smp::stats::{GROUPS, GroupNames, ReplanStats, VehicleStats};
use hwirl_core::wire::smp::{Request, Response, rc};

use super::Firmware;
use crate::layout::{ERASE_SIZE, FLASH_LEN};

/// Sectors of the flash.
pub const SECTORS: usize = FLASH_LEN / ERASE_SIZE;

/// A flash that counts the erases of each of its sectors since power-on (an erase that
/// fails counts too: it may have begun).
#[derive(Debug)]
pub struct WearCounter<F> {
    inner: F,
    erases: [u32; SECTORS],
}

impl<F> WearCounter<F> {
    /// Count the erases of `inner`, from none.
    pub const fn new(inner: F) -> WearCounter<F> {
        WearCounter {
            inner,
            erases: [0; SECTORS],
        }
    }

    /// The flash.
    pub const fn inner(&self) -> &F {
        &self.inner
    }

    /// The flash, mutably.
    pub fn inner_mut(&mut self) -> &mut F {
        &mut self.inner
    }

    /// Give the flash back.
    pub fn into_inner(self) -> F {
        self.inner
    }

    /// Erases of each sector.
    pub const fn erases(&self) -> &[u32; SECTORS] {
        &self.erases
    }

    /// All erases, and those of the sector erased most.
    pub fn totals(&self) -> (u64, u64) {
        let total = self
            .erases
            .iter()
            .fold(0u64, |t, &n| t.saturating_add(u64::from(n)));
        let max = self.erases.iter().copied().max().unwrap_or(0);
        (total, u64::from(max))
    }
}

impl<F: ErrorType> ErrorType for WearCounter<F> {
    type Error = F::Error;
}

impl<F: ReadNorFlash> ReadNorFlash for WearCounter<F> {
    const READ_SIZE: usize = F::READ_SIZE;

    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), Self::Error> {
        self.inner.read(offset, bytes)
    }

    fn capacity(&self) -> usize {
        self.inner.capacity()
    }
}

impl<F: NorFlash> NorFlash for WearCounter<F> {
    const WRITE_SIZE: usize = F::WRITE_SIZE;
    const ERASE_SIZE: usize = F::ERASE_SIZE;

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), Self::Error> {
        self.inner.write(offset, bytes)
    }

    fn erase(&mut self, from: u32, to: u32) -> Result<(), Self::Error> {
        let (first, end) = (
            from as usize / ERASE_SIZE,
            (to as usize).div_ceil(ERASE_SIZE),
        );
        for n in self
            .erases
            .get_mut(first..end.min(SECTORS))
            .unwrap_or(&mut [])
        {
            *n = n.saturating_add(1);
        }
        self.inner.erase(from, to)
    }
}

/// What the firmware counts itself, for the statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Counts {
    /// Boots since power-on.
    pub(super) boots: u32,
    /// Upload chunks refused.
    pub(super) refused: u32,
    /// The drive, as the control loop last reported it.
    pub(super) drive: DriveSummary,
    /// The style deviation the control loop last reported.
    pub(super) deviation: Option<f32>,
    /// Re-planning since the last boot, as the control loop last reported it.
    pub(super) replan: ReplanStats,
}

impl Counts {
    /// None yet.
    pub(super) const fn new() -> Counts {
        Counts {
            boots: 0,
            refused: 0,
            drive: DriveSummary::new(),
            deviation: None,
            replan: ReplanStats {
                replans: 0,
                plans_started: 0,
                last_sweeps: 0,
                planning: false,
                estimate_ppm: None,
            },
        }
    }
}

impl<F: NorFlash> Firmware<F> {
    /// The control loop's report of its drive so far (steps, collisions, lanes) and its
    /// style deviation, for the statistics.
    pub fn report_drive(&mut self, drive: &DriveSummary, deviation: Option<f32>) {
        self.counts.drive = *drive;
        self.counts.deviation = deviation;
    }

    /// The control loop's report of its on-board re-planning since the last boot (a
    /// boot clears it: the image's table drives again).
    pub fn report_replan(&mut self, replan: ReplanStats) {
        self.counts.replan = replan;
    }

    /// The flash's erases per sector since power-on.
    pub const fn erases(&self) -> &[u32; SECTORS] {
        self.flash.erases()
    }

    /// The statistics' values now.
    pub fn statistics(&self) -> VehicleStats {
        let d = &self.counts.drive;
        let [l0, _, _, _, l4] = d.lane_steps();
        let (flash_erases, max_sector_erases) = self.flash.totals();
        VehicleStats {
            steps: u64::from(d.steps()),
            collisions: u64::from(d.collisions()),
            off_road_steps: u64::from(l0).saturating_add(u64::from(l4)),
            // Non-negative and finite by the tracker's definition; `as` saturates. Rounded
            // by adding one half (`f64::round` is std-only: this is the no_std firmware).
            style_dev_ppm: self
                .counts
                .deviation
                .map(|x| (f64::from(x) * 1e6 + 0.5) as u64),
            boots: u64::from(self.counts.boots),
            refused_uploads: u64::from(self.counts.refused),
            security_counter: self.booted.counter,
            flash_erases,
            max_sector_erases,
            replan: self.counts.replan,
        }
    }

    /// The answer to a statistics request (list, or one group by name).
    pub(super) fn statistics_answer<'r>(&self, request: &Request<'_>) -> Response<'r> {
        match request {
            Request::StatGroup { name } => match self.statistics().group(name) {
                Some(g) => Response::Stats(g),
                None => Response::error(rc::ENOENT, "no statistics group of that name"),
            },
            _ => Response::StatList(GroupNames::from_slice(&GROUPS).unwrap_or_default()),
        }
    }
}
