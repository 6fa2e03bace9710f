//! The recorded drive: the control loop's latest steps in a bounded buffer in RAM, served
//! as the file [`DRIVE_FILE`] over the SMP file group (`smpmgr file download
//! /drive.csv`) in the trajectory CSV that `hwirl drive --csv` writes
//! ([`hwirl_core::trajectory`]), so `hwirl train --demo` learns from what the vehicle drove.
//!
//! - **What is kept.** Each step is its pair index (`state * 5 + action`, 2 bytes) in a ring
//!   of [`RECORD_STEPS`] steps; the file holds the latest [`FILE_STEPS`] of them (two
//!   minutes at 10 Hz, the paper's demonstration), its `t` counting from 0 at the oldest
//!   step it holds. When the ring is full the oldest step is overwritten: the file is
//!   always the latest two minutes. The record is RAM only: it starts empty at power-on
//!   and continues through resets (the car keeps driving through them).
//! - **A download is a snapshot.** The request at offset 0 pins the file's rows as they are
//!   then (their first step and count); every later chunk is cut from those same rows, so
//!   the file a client assembles is consistent while the car drives on. The ring's
//!   [`RECORD_STEPS`] - [`FILE_STEPS`] extra steps are the time a download has
//!   ([`DOWNLOAD_STEPS`] steps, 10 s): once the pinned rows are overwritten, the next
//!   chunk is refused with `FS_MGMT_ERR_FILE_OFFSET_NOT_VALID` (the file changed) and the
//!   client downloads again. One download at a time: an offset other than 0 from a client
//!   that did not pin the rows is refused the same way.
//!
//! RAM: `2 * RECORD_STEPS` bytes of steps and a few words (`size_of::<DriveRecord>()`,
//! 2,640 bytes; the firmware state's figure in BENCHMARKS.md includes it).

use hwirl_core::highway::{Action, Lane, State, pair_from_index, pair_index};
use hwirl_core::trajectory::{csv_len, read_csv};
use hwirl_core::wire::smp::file::fs_err;
pub use hwirl_core::wire::smp::file::{CHUNK_LEN, DRIVE_FILE};

use crate::update::ClientId;

/// Rows of the file: the latest two minutes at 10 Hz.
pub const FILE_STEPS: usize = 1200;

/// Steps a download has before the rows it pinned are overwritten (10 s at 10 Hz).
pub const DOWNLOAD_STEPS: usize = 100;

/// Steps the ring holds.
pub const RECORD_STEPS: usize = FILE_STEPS + DOWNLOAD_STEPS;

/// What a never-written slot reads as (unreachable: a slot is read only once written).
const NO_STEP: (State, Action) = (
    State::clamped(Lane::Middle, [9, 9, 9]),
    Action::steer_to(Lane::Middle),
);

/// The rows a download pinned at offset 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Pinned {
    client: ClientId,
    /// The number (since power-on) of its first step.
    first: u64,
    rows: u32,
}

/// A chunk of the file, as a download answer carries it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Chunk {
    /// Bytes written to the caller's buffer.
    pub n: usize,
    /// The file's length (of the pinned rows), for the answer at offset 0.
    pub len: u64,
}

/// The latest steps of the drive, and the download in progress.
#[derive(Clone, Debug)]
pub struct DriveRecord {
    pairs: [u16; RECORD_STEPS],
    /// Steps recorded since power-on.
    total: u64,
    pinned: Option<Pinned>,
}

impl Default for DriveRecord {
    fn default() -> Self {
        DriveRecord::new()
    }
}

impl DriveRecord {
    /// Nothing recorded.
    pub const fn new() -> DriveRecord {
        DriveRecord {
            pairs: [0; RECORD_STEPS],
            total: 0,
            pinned: None,
        }
    }

    /// Record one control step: the state the ego was in and the action it took.
    pub fn record(&mut self, state: State, action: Action) {
        // A pair index is below 25,000: it fits.
        let pair = u16::try_from(pair_index(state, action)).unwrap_or(0);
        let slot = self.slot(self.total);
        if let Some(p) = self.pairs.get_mut(slot) {
            *p = pair;
        }
        self.total = self.total.saturating_add(1);
    }

    /// Steps recorded since power-on.
    pub const fn total(&self) -> u64 {
        self.total
    }

    /// Rows of the file now.
    pub fn rows(&self) -> usize {
        usize::try_from(self.total).map_or(FILE_STEPS, |t| t.min(FILE_STEPS))
    }

    /// The file's length now, in bytes.
    pub fn file_len(&self) -> usize {
        csv_len(self.rows())
    }

    fn slot(&self, step: u64) -> usize {
        // Below RECORD_STEPS: fits.
        (step.checked_rem(RECORD_STEPS as u64).unwrap_or(0)) as usize
    }

    /// Step number `step` (since power-on), while the ring holds it.
    fn step(&self, step: u64) -> (State, Action) {
        self.pairs
            .get(self.slot(step))
            .and_then(|&p| pair_from_index(usize::from(p)))
            .unwrap_or(NO_STEP)
    }

    /// Whether the ring still holds step `first`.
    fn holds(&self, first: u64) -> bool {
        self.total.saturating_sub(RECORD_STEPS as u64) <= first
    }

    /// Fill `out` (at most [`CHUNK_LEN`] bytes used) with the file's bytes from `off`, for
    /// `client`. Offset 0 pins the rows (see the module docs); the last chunk ends the
    /// download.
    ///
    /// # Errors
    /// The group's code ([`fs_err`]): `FILE_OFFSET_NOT_VALID` when `client` pinned no rows
    /// or its rows were overwritten, `FILE_OFFSET_LARGER_THAN_FILE` past the end.
    pub fn download(&mut self, client: ClientId, off: u64, out: &mut [u8]) -> Result<Chunk, u16> {
        if off == 0 {
            let rows = self.rows();
            self.pinned = Some(Pinned {
                client,
                first: self.total.saturating_sub(rows as u64),
                rows: u32::try_from(rows).unwrap_or(0),
            });
        }
        let pinned = match self.pinned {
            Some(p) if p.client == client && self.holds(p.first) => p,
            Some(p) if p.client == client => {
                self.pinned = None;
                return Err(fs_err::FILE_OFFSET_NOT_VALID);
            }
            _ => return Err(fs_err::FILE_OFFSET_NOT_VALID),
        };
        let rows = pinned.rows as usize;
        let len = csv_len(rows) as u64;
        if off > len {
            return Err(fs_err::FILE_OFFSET_LARGER_THAN_FILE);
        }
        let Some(out) = out.get_mut(..CHUNK_LEN.min(out.len())) else {
            return Err(fs_err::UNKNOWN);
        };
        let first = pinned.first;
        let n = read_csv(
            rows,
            |i| self.step(first.saturating_add(i as u64)),
            off as usize,
            out,
        );
        if off.saturating_add(n as u64) >= len {
            // Complete: the next download pins the rows anew.
            self.pinned = None;
        }
        Ok(Chunk { n, len })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{Controller, Pilot};
    use hwirl_core::highway::TrafficModel;
    use hwirl_core::trajectory::{HEADER, MAX_ROW_LEN, row};
    use std::vec::Vec;

    /// Drive `n` steps of the fallback into `record`; returns the steps.
    fn drive(record: &mut DriveRecord, c: &mut Controller<'_>, n: usize) -> Vec<(State, Action)> {
        (0..n)
            .map(|_| {
                let (s, a) = c.step();
                record.record(s, a);
                (s, a)
            })
            .collect()
    }

    /// The CSV of `steps`, `t` from 0.
    fn csv(steps: &[(State, Action)]) -> Vec<u8> {
        let mut v = HEADER.as_bytes().to_vec();
        let mut r = [0u8; MAX_ROW_LEN];
        for (t, &(s, a)) in steps.iter().enumerate() {
            let n = row(t as u64, s, a, &mut r);
            v.extend_from_slice(&r[..n]);
        }
        v
    }

    /// Download the whole file as smpclient does (each next offset the last chunk's end),
    /// running `between` after each chunk.
    fn download(
        record: &mut DriveRecord,
        client: ClientId,
        mut between: impl FnMut(&mut DriveRecord),
    ) -> Result<Vec<u8>, u16> {
        let mut file = Vec::new();
        let mut len = None;
        loop {
            let mut out = [0u8; CHUNK_LEN];
            let chunk = record.download(client, file.len() as u64, &mut out)?;
            len.get_or_insert(chunk.len);
            file.extend_from_slice(&out[..chunk.n]);
            if file.len() as u64 == len.unwrap() {
                return Ok(file);
            }
            assert!(chunk.n > 0, "an empty chunk before the end");
            between(record);
        }
    }

    #[test]
    fn the_file_is_the_latest_two_minutes_with_t_from_its_first_step() {
        let mut c = Controller::new(Pilot::Fallback, TrafficModel::DEFAULT, 11);
        let mut r = DriveRecord::new();
        assert_eq!(download(&mut r, 1, |_| ()).unwrap(), HEADER.as_bytes());
        let first = drive(&mut r, &mut c, 700);
        assert_eq!(download(&mut r, 1, |_| ()).unwrap(), csv(&first));
        // Past the ring's size: the oldest steps are gone, the latest 1,200 stay.
        let mut all = first;
        all.extend(drive(&mut r, &mut c, 2_345));
        let file = download(&mut r, 1, |_| ()).unwrap();
        assert_eq!(file, csv(&all[all.len() - FILE_STEPS..]));
        assert_eq!(file.len(), r.file_len());
        assert_eq!(r.total(), 3_045);
    }

    #[test]
    fn a_download_is_the_snapshot_of_its_first_chunk_until_its_rows_are_overwritten() {
        let mut c = Controller::new(Pilot::Fallback, TrafficModel::DEFAULT, 12);
        let mut r = DriveRecord::new();
        let steps = drive(&mut r, &mut c, 1_500);
        let expected = csv(&steps[steps.len() - FILE_STEPS..]);
        // The car drives on while the chunks are fetched: the file is the one pinned.
        let mut c2 = c.clone();
        let file = download(&mut r, 1, |r| {
            drive(r, &mut c2, 5);
        })
        .unwrap();
        assert_eq!(file, expected);
        assert!(expected.len() > 10 * CHUNK_LEN, "several chunks");
        // Overwritten under a download: refused, and a new download starts afresh.
        let mut c3 = c.clone();
        assert_eq!(
            download(&mut r, 1, |r| {
                drive(r, &mut c3, DOWNLOAD_STEPS + 1);
            }),
            Err(fs_err::FILE_OFFSET_NOT_VALID)
        );
        let mut out = [0u8; CHUNK_LEN];
        assert_eq!(
            r.download(1, 500, &mut out),
            Err(fs_err::FILE_OFFSET_NOT_VALID)
        );
        assert!(download(&mut r, 1, |_| ()).is_ok());
        // Another client's chunk, and an offset past the end.
        r.download(1, 0, &mut out).unwrap();
        assert_eq!(
            r.download(2, 500, &mut out),
            Err(fs_err::FILE_OFFSET_NOT_VALID)
        );
        let len = r.file_len() as u64;
        assert_eq!(
            r.download(1, len + 1, &mut out),
            Err(fs_err::FILE_OFFSET_LARGER_THAN_FILE)
        );
        assert_eq!(r.download(1, len, &mut out).unwrap().n, 0);
    }

    #[test]
    fn the_record_takes_the_ram_the_docs_say() {
        assert_eq!(core::mem::size_of::<DriveRecord>(), 2_640);
    }
}
