//! The security counter: MCUboot's hardware rollback protection on the two counter
//! sectors of [`crate::layout`].
//!
//! Boot reads it ([`read`]) and never boots an image whose sequence number (its security
//! counter TLV) is below it; an upload below it is refused. It is raised ([`raise`]) when
//! an image is confirmed, and at a boot of a confirmed image above it (a power cut may have
//! fallen between the confirm flag and the raise). A raise erases and writes the copy that
//! does not hold the current value, so whatever a power cut interrupts, the other copy
//! still holds at least the old value: the higher valid copy wins, and the counter never
//! goes down.
//!
//! ```
//! use hwirl_fw::counter;
//! use hwirl_fw::layout::FLASH_LEN;
//! use hwirl_fw::sim::flash::SimFlash;
//!
//! let mut flash = SimFlash::<4>::in_memory(FLASH_LEN, 0xff, 1);
//! assert_eq!(counter::read(&mut flash).unwrap().value, 0);
//! counter::raise(&mut flash, 11).unwrap();
//! counter::raise(&mut flash, 2).unwrap(); // never lowered
//! assert_eq!(counter::read(&mut flash).unwrap().value, 11);
//! ```

use embedded_storage::nor_flash::{NorFlash, ReadNorFlash};

use crate::layout::{COUNTER_LEN, CounterRecord, ERASE_SIZE, counter_sector};

/// What the two copies hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Counter {
    /// The counter: the higher valid copy (0 when neither is valid).
    pub value: u64,
    /// Each copy's value, `None` when erased, torn or damaged.
    pub copies: [Option<u64>; 2],
}

/// Read both copies.
///
/// # Errors
/// A flash error.
pub fn read<F: ReadNorFlash>(flash: &mut F) -> Result<Counter, F::Error> {
    let mut copies = [None; 2];
    for (copy, dst) in copies.iter_mut().enumerate() {
        let mut r = [0u8; COUNTER_LEN];
        flash.read(counter_sector(copy), &mut r)?;
        *dst = CounterRecord::decode(&r, copy).map(|c| c.value);
    }
    let value = copies.iter().flatten().copied().max().unwrap_or(0);
    Ok(Counter { value, copies })
}

/// Raise the counter to `to` (nothing when it is there already); returns the counter now.
///
/// # Errors
/// A flash error (the counter is then the old value or `to`, never lower).
pub fn raise<F: NorFlash>(flash: &mut F, to: u64) -> Result<u64, F::Error> {
    let now = read(flash)?;
    if now.value >= to {
        return Ok(now.value);
    }
    // Overwrite the copy that does not hold the current value.
    let copy = usize::from(now.copies[0] == Some(now.value));
    let at = counter_sector(copy);
    flash.erase(at, at.saturating_add(ERASE_SIZE as u32))?;
    flash.write(at, &CounterRecord { value: to }.encode(copy))?;
    Ok(to)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::FLASH_LEN;
    use crate::sim::flash::SimFlash;

    #[test]
    fn a_raise_cut_anywhere_never_lowers_the_counter() {
        // Raise 0 -> 5 -> 9 -> 12, cutting the last raise at every byte operation.
        let mut base = SimFlash::<4>::in_memory(FLASH_LEN, 0xff, 1);
        for v in [5, 9] {
            assert_eq!(raise(&mut base, v).unwrap(), v);
        }
        let contents = base.contents().to_vec();
        let mut k = 0;
        loop {
            let mut f = SimFlash::<4>::from_bytes(contents.clone(), 0xff, k);
            f.set_power_budget(Some(k));
            let done = raise(&mut f, 12).is_ok();
            f.power_on();
            let c = read(&mut f).unwrap();
            assert!(c.value == 9 || c.value == 12, "cut at {k}: {c:?}");
            // The copy that held 9 is untouched.
            assert!(c.copies.contains(&Some(9)) || c.value == 12, "cut at {k}");
            if done {
                assert_eq!(c.value, 12);
                break;
            }
            k += 1;
        }
        assert!(
            k > ERASE_SIZE as u64,
            "the raise erased a sector: {k} operations"
        );
    }
}
