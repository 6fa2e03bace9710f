//! A simulated NOR flash, honest about what a chip refuses, with power cuts.
//!
//! * Sectors of [`ERASE_SIZE`] (4096) bytes; an erase sets a sector to the erased value
//!   (0xFF, or 0x00 for chips that erase to zero).
//! * Writes of whole words of `W` bytes (the const parameter: 1, 4 or 8), at aligned
//!   offsets. A word may be written only when all its bytes are erased: writing an
//!   already-written word is an error, as on the real chips and in MCUboot's simulator.
//! * Misaligned or out-of-range operations are errors and change nothing.
//! * A power budget counts byte operations (each byte written or erased is one). When it
//!   runs out in the middle of an operation, the bytes before the cut are done, the rest
//!   of the word (write) or sector (erase) is left undefined, filled from a seeded
//!   pattern, and the flash is off: every operation fails with [`FlashError::PowerCut`]
//!   until [`SimFlash::power_on`].
//! * Optionally backed by a file: every change is written through, so a power cycle is a
//!   process restart.
//!
//! ```
//! use embedded_storage::nor_flash::{NorFlash, ReadNorFlash};
//! use hwirl_fw::sim::flash::{FlashError, SimFlash};
//!
//! let mut f = SimFlash::<4>::in_memory(8192, 0xff, 1);
//! f.write(0, &[1, 2, 3, 4]).unwrap();
//! assert_eq!(f.write(0, &[0, 0, 0, 0]), Err(FlashError::AlreadyWritten { offset: 0 }));
//! assert_eq!(f.write(2, &[0; 4]), Err(FlashError::NotAligned));
//! f.set_power_budget(Some(2)); // the next write is cut after two bytes
//! assert_eq!(f.write(4, &[9, 9, 9, 9]), Err(FlashError::PowerCut));
//! f.power_on();
//! let mut word = [0u8; 4];
//! f.read(4, &mut word).unwrap();
//! assert_eq!(word[..2], [9, 9]); // the rest of the word is undefined
//! ```

use std::fmt;
use std::fs::File;
use std::io::Read;
use std::os::unix::fs::FileExt;
use std::path::Path;
#[allow(unused_imports)]
use std::prelude::rust_2024::*;
use std::vec::Vec;
#[allow(unused_imports)]
use std::{format, vec};

use embedded_storage::nor_flash::{
    ErrorType, NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash,
};
use hwirl_core::simulator::Rng;

use crate::layout::ERASE_SIZE;

/// What a flash operation refused or suffered.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FlashError {
    /// An offset or length not a multiple of the write or erase size.
    NotAligned,
    /// Beyond the end of the flash.
    OutOfBounds,
    /// A write to a word that is not erased.
    AlreadyWritten {
        /// The word's offset.
        offset: u32,
    },
    /// The power was cut (during this operation or before it).
    PowerCut,
    /// The backing file could not be written.
    Io,
}

impl fmt::Display for FlashError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FlashError::NotAligned => f.write_str("misaligned flash operation"),
            FlashError::OutOfBounds => f.write_str("flash operation out of range"),
            FlashError::AlreadyWritten { offset } => {
                write!(f, "write to an already written word at {offset:#x}")
            }
            FlashError::PowerCut => f.write_str("power cut"),
            FlashError::Io => f.write_str("cannot write the flash file"),
        }
    }
}

impl std::error::Error for FlashError {}

impl NorFlashError for FlashError {
    fn kind(&self) -> NorFlashErrorKind {
        match self {
            FlashError::NotAligned => NorFlashErrorKind::NotAligned,
            FlashError::OutOfBounds => NorFlashErrorKind::OutOfBounds,
            _ => NorFlashErrorKind::Other,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Power {
    On,
    Budget(u64),
    Off,
}

/// The simulated flash with write size `W` (see the module docs).
#[derive(Debug)]
pub struct SimFlash<const W: usize> {
    data: Vec<u8>,
    erased: u8,
    file: Option<File>,
    power: Power,
    pattern: Rng,
    ops: u64,
}

/// Why a flash file could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// Reading or creating the file failed.
    // The I/O error is part of the message, not also a `source` (see `SimError::Io`).
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        error: std::io::Error,
    },
    /// Another process holds the file's lock (another `hwirl-fw` runs on it).
    #[error("{path}: in use by another hwirl-fw (the flash file is locked)")]
    Locked {
        /// The file.
        path: String,
    },
    /// The file is not a flash of the expected size.
    #[error("{path}: {found} bytes, expected a flash file of {expected} bytes")]
    Size {
        /// The file.
        path: String,
        /// Its length.
        found: u64,
        /// The flash size.
        expected: usize,
    },
}

impl<const W: usize> SimFlash<W> {
    const CHECK: () = assert!(W > 0 && ERASE_SIZE.is_multiple_of(W));

    /// An erased flash of `len` bytes in memory; `seed` seeds the torn-data pattern.
    pub fn in_memory(len: usize, erased: u8, seed: u64) -> SimFlash<W> {
        let () = Self::CHECK;
        SimFlash {
            data: std::vec![erased; len],
            erased,
            file: None,
            power: Power::On,
            pattern: Rng::new(seed),
            ops: 0,
        }
    }

    /// A flash holding `data` in memory.
    pub fn from_bytes(data: Vec<u8>, erased: u8, seed: u64) -> SimFlash<W> {
        let () = Self::CHECK;
        SimFlash {
            data,
            erased,
            file: None,
            power: Power::On,
            pattern: Rng::new(seed),
            ops: 0,
        }
    }

    /// Open the flash file at `path` (`len` bytes), creating it erased if it is missing,
    /// and lock it exclusively for as long as the flash lives (a second process gets
    /// [`OpenError::Locked`]: two firmwares on one flash could undo each other's updates).
    ///
    /// # Errors
    /// The file cannot be read or created, is locked by another process, or has another
    /// size (an existing empty file too: it is not a flash, and is never re-initialised).
    pub fn open(path: &Path, len: usize, erased: u8, seed: u64) -> Result<SimFlash<W>, OpenError> {
        let io = |error| OpenError::Io {
            path: path.display().to_string(),
            error,
        };
        // A folder, a FIFO or a device (`/dev/zero`) is not a flash file: refused before
        // it is opened (opening a FIFO can block; a device accepts the erase and "works").
        if let Ok(meta) = std::fs::metadata(path)
            && !meta.is_file()
        {
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "not a regular file",
            )));
        }
        let created = File::options()
            .read(true)
            .write(true)
            .create_new(true)
            .open(path);
        let (mut file, new) = match created {
            Ok(f) => (f, true),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => (
                File::options()
                    .read(true)
                    .write(true)
                    .open(path)
                    .map_err(io)?,
                false,
            ),
            Err(e) => return Err(io(e)),
        };
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(OpenError::Locked {
                    path: path.display().to_string(),
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
        }
        let found = file.metadata().map_err(io)?.len();
        let data = if new && found == 0 {
            let data = std::vec![erased; len];
            file.write_all_at(&data, 0).map_err(io)?;
            file.sync_all().map_err(io)?;
            data
        } else if found == len as u64 {
            let mut data = Vec::with_capacity(len);
            file.read_to_end(&mut data).map_err(io)?;
            data
        } else {
            return Err(OpenError::Size {
                path: path.display().to_string(),
                found,
                expected: len,
            });
        };
        let mut flash = SimFlash::from_bytes(data, erased, seed);
        flash.file = Some(file);
        Ok(flash)
    }

    /// The flash contents.
    pub fn contents(&self) -> &[u8] {
        &self.data
    }

    /// The erased value.
    pub const fn erased(&self) -> u8 {
        self.erased
    }

    /// Byte operations done so far (bytes written plus bytes erased).
    pub const fn ops(&self) -> u64 {
        self.ops
    }

    /// Cut the power after `budget` more byte operations (`None`: never).
    pub fn set_power_budget(&mut self, budget: Option<u64>) {
        self.power = budget.map_or(Power::On, Power::Budget);
    }

    /// Power on again after a cut, with no budget.
    pub fn power_on(&mut self) {
        self.power = Power::On;
    }

    /// Whether the power is cut.
    pub fn is_off(&self) -> bool {
        self.power == Power::Off
    }

    fn check_on(&self) -> Result<(), FlashError> {
        if self.power == Power::Off {
            Err(FlashError::PowerCut)
        } else {
            Ok(())
        }
    }

    /// Spend one byte operation; false when the power is cut right now.
    fn spend(&mut self) -> bool {
        match self.power {
            Power::On => {}
            Power::Off | Power::Budget(0) => {
                self.power = Power::Off;
                return false;
            }
            Power::Budget(n) => self.power = Power::Budget(n.saturating_sub(1)),
        }
        self.ops = self.ops.saturating_add(1);
        true
    }

    fn range(&self, offset: u32, len: usize) -> Result<std::ops::Range<usize>, FlashError> {
        let start = offset as usize;
        let end = start.checked_add(len).ok_or(FlashError::OutOfBounds)?;
        if end > self.data.len() {
            return Err(FlashError::OutOfBounds);
        }
        Ok(start..end)
    }

    fn persist(&mut self, range: std::ops::Range<usize>) -> Result<(), FlashError> {
        if let (Some(file), Some(bytes)) = (&self.file, self.data.get(range.clone())) {
            file.write_all_at(bytes, range.start as u64)
                .map_err(|_| FlashError::Io)?;
        }
        Ok(())
    }

    /// Fill `range` with the undefined pattern of a torn operation.
    fn tear(&mut self, range: std::ops::Range<usize>) {
        for b in self.data.get_mut(range).into_iter().flatten() {
            *b = self.pattern.next_u32() as u8;
        }
    }
}

impl<const W: usize> ErrorType for SimFlash<W> {
    type Error = FlashError;
}

impl<const W: usize> ReadNorFlash for SimFlash<W> {
    const READ_SIZE: usize = 1;

    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), FlashError> {
        self.check_on()?;
        let r = self.range(offset, bytes.len())?;
        bytes.copy_from_slice(self.data.get(r).ok_or(FlashError::OutOfBounds)?);
        Ok(())
    }

    fn capacity(&self) -> usize {
        self.data.len()
    }
}

impl<const W: usize> NorFlash for SimFlash<W> {
    const WRITE_SIZE: usize = W;
    const ERASE_SIZE: usize = ERASE_SIZE;

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), FlashError> {
        self.check_on()?;
        if !(offset as usize).is_multiple_of(W) || !bytes.len().is_multiple_of(W) {
            return Err(FlashError::NotAligned);
        }
        let r = self.range(offset, bytes.len())?;
        let erased = self.erased;
        let target = self.data.get(r.clone()).ok_or(FlashError::OutOfBounds)?;
        for (i, word) in target.chunks(W).enumerate() {
            if word.iter().any(|&b| b != erased) {
                let offset = offset.saturating_add((i * W) as u32);
                return Err(FlashError::AlreadyWritten { offset });
            }
        }
        for (i, &b) in bytes.iter().enumerate() {
            let at = r.start + i;
            if !self.spend() {
                let word_end = (at / W + 1) * W;
                if at % W != 0 {
                    self.tear(at..word_end);
                }
                self.persist(r.start..word_end.max(at))?;
                return Err(FlashError::PowerCut);
            }
            if let Some(d) = self.data.get_mut(at) {
                *d = b;
            }
        }
        self.persist(r)
    }

    fn erase(&mut self, from: u32, to: u32) -> Result<(), FlashError> {
        self.check_on()?;
        let (from, to) = (from as usize, to as usize);
        if !from.is_multiple_of(ERASE_SIZE) || !to.is_multiple_of(ERASE_SIZE) || to < from {
            return Err(FlashError::NotAligned);
        }
        if to > self.data.len() {
            return Err(FlashError::OutOfBounds);
        }
        for at in from..to {
            if !self.spend() {
                let sector_end = (at / ERASE_SIZE + 1) * ERASE_SIZE;
                self.tear(at..sector_end);
                self.persist(from..sector_end)?;
                return Err(FlashError::PowerCut);
            }
            if let Some(d) = self.data.get_mut(at) {
                *d = self.erased;
            }
        }
        self.persist(from..to)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_refuses_what_a_chip_refuses() {
        let mut f = SimFlash::<8>::in_memory(2 * ERASE_SIZE, 0x00, 1);
        assert_eq!(f.write(4, &[1; 8]), Err(FlashError::NotAligned));
        assert_eq!(f.write(0, &[1; 4]), Err(FlashError::NotAligned));
        assert_eq!(f.write(8192, &[1; 8]), Err(FlashError::OutOfBounds));
        assert_eq!(f.erase(0, 100), Err(FlashError::NotAligned));
        assert_eq!(f.erase(0, 3 * 4096), Err(FlashError::OutOfBounds));
        f.write(8, &[5; 16]).unwrap();
        assert_eq!(
            f.write(0, &[5; 16]),
            Err(FlashError::AlreadyWritten { offset: 8 })
        );
        // Nothing of the refused write happened.
        assert_eq!(&f.contents()[..8], &[0; 8]);
        f.erase(0, 4096).unwrap();
        assert!(f.contents()[..4096].iter().all(|&b| b == 0));
        f.write(8, &[6; 8]).unwrap();
        assert_eq!(f.ops(), 16 + 4096 + 8);
        let mut out = [0u8; 9];
        assert_eq!(f.read(8188, &mut out), Err(FlashError::OutOfBounds));
    }

    #[test]
    fn a_cut_tears_the_word_or_sector_it_falls_in() {
        let mut f = SimFlash::<4>::in_memory(2 * ERASE_SIZE, 0xff, 7);
        f.set_power_budget(Some(6));
        assert_eq!(f.write(0, &[0x11; 8]), Err(FlashError::PowerCut));
        assert!(f.is_off());
        let mut b = [0u8; 1];
        assert_eq!(f.read(0, &mut b), Err(FlashError::PowerCut));
        f.power_on();
        let c = f.contents();
        assert_eq!(&c[..6], &[0x11; 6]);
        // Bytes 6 and 7 are the pattern; the next word is untouched.
        assert_eq!(&c[8..12], &[0xff; 4]);
        // A cut at a word boundary tears nothing.
        f.set_power_budget(Some(4));
        assert_eq!(f.write(8, &[0x22; 8]), Err(FlashError::PowerCut));
        f.power_on();
        assert_eq!(
            &f.contents()[8..16],
            &[0x22, 0x22, 0x22, 0x22, 0xff, 0xff, 0xff, 0xff]
        );
        // An erase cut after 100 bytes: 100 erased, the rest of the sector undefined.
        f.set_power_budget(Some(100));
        assert_eq!(f.erase(0, 8192), Err(FlashError::PowerCut));
        f.power_on();
        assert!(f.contents()[..100].iter().all(|&b| b == 0xff));
        assert!(f.contents()[100..4096].iter().any(|&b| b != 0xff));
    }

    #[test]
    fn the_file_holds_the_flash_across_a_restart() {
        let dir = std::env::temp_dir().join(format!("hwirl-fw-flash-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("flash.bin");
        let _ = std::fs::remove_file(&path);
        {
            let mut f = SimFlash::<4>::open(&path, 8192, 0xff, 1).unwrap();
            f.write(4096, &[1, 2, 3, 4]).unwrap();
            f.set_power_budget(Some(2));
            assert_eq!(f.write(4100, &[5, 6, 7, 8]), Err(FlashError::PowerCut));
        }
        let f = SimFlash::<4>::open(&path, 8192, 0xff, 1).unwrap();
        assert_eq!(&f.contents()[4096..4102], &[1, 2, 3, 4, 5, 6]);
        // Finding: two firmwares on one flash file accepted a rollback. The file is
        // locked while a flash lives.
        let err = SimFlash::<4>::open(&path, 8192, 0xff, 1).unwrap_err();
        assert!(matches!(err, OpenError::Locked { .. }), "{err}");
        assert!(err.to_string().contains("in use by another hwirl-fw"));
        drop(f);
        let err = SimFlash::<4>::open(&path, 4096, 0xff, 1).unwrap_err();
        assert!(
            err.to_string()
                .contains("8192 bytes, expected a flash file of 4096")
        );
        // Finding (issue 15): an existing empty file was silently re-initialised as an
        // erased flash. It is refused; only a missing file is created.
        let empty = dir.join("empty.bin");
        std::fs::write(&empty, b"").unwrap();
        let err = SimFlash::<4>::open(&empty, 8192, 0xff, 1).unwrap_err();
        assert!(
            err.to_string()
                .contains("0 bytes, expected a flash file of 8192"),
            "{err}"
        );
        assert_eq!(std::fs::metadata(&empty).unwrap().len(), 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
