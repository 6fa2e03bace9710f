//! Where things are in flash: two boot record sectors, image slots A and B, then the two
//! copies of the security counter.
//!
//! ```text
//! offset 0        4096       8192                      8192 + SLOT_LEN     COUNTER_AT      FLASH_LEN
//! | records of A | records of B | slot A (111 sectors) | slot B (111 sectors) | counter 0 | counter 1 |
//! ```
//!
//! Each slot holds one image of at most [`SLOT_LEN`] bytes (>= `MAX_IMAGE_LEN`, the largest
//! image with every section). Its record sector holds four write-once fields, erased
//! together with the slot when an update begins:
//!
//! | offset | size | field | meaning |
//! | --- | --- | --- | --- |
//! | 0 | 32 | commit | magic `HWBR`, record version, slot, image length, image CRC, sequence, CRC-32 of the record: the image is complete and verified (staged). Written last in an upload; a torn commit fails its CRC |
//! | 32 | 8 | attempt | any value but erased: the image was booted in its test state |
//! | 40 | 8 | confirm | exactly [`CONFIRM_MAGIC`]: the image passed its self-test, or was confirmed over SMP (permanent) |
//! | 48 | 8 | test | any value but erased: the image is marked for a test boot (MCUmgr's image state write "test") |
//!
//! The security counter (MCUboot's hardware rollback protection) has its own two sectors,
//! one copy of [`CounterRecord`] in each, never erased with a slot. It only grows: a raise
//! erases and writes the copy that does not hold the current value, so a power cut leaves
//! the other copy intact, and the higher valid copy wins.
//!
//! Every field is a whole number of 8-byte words, so each is written with aligned writes
//! for a flash write size of 1, 2, 4 or 8 bytes, and never written twice between erases.
//! Both erased values (0xFF and 0x00) are handled: the magic values contain neither
//! all-ones nor all-zero words.

use hwirl_core::image::{MAX_IMAGE_LEN, crc32};
use hwirl_core::wire::Slot;

/// The erase granularity the layout is built on (a sector).
pub const ERASE_SIZE: usize = 4096;
/// The largest write granularity the layout supports.
pub const MAX_WRITE_SIZE: usize = 8;
/// Sectors of one image slot: enough for the largest image.
pub const SLOT_SECTORS: usize = MAX_IMAGE_LEN.div_ceil(ERASE_SIZE);
/// Bytes of one image slot.
pub const SLOT_LEN: usize = SLOT_SECTORS * ERASE_SIZE;
/// Bytes of the record area (one sector per slot).
pub const RECORDS_LEN: usize = 2 * ERASE_SIZE;
/// Offset of the first security counter sector (the second follows it).
pub const COUNTER_AT: usize = RECORDS_LEN + 2 * SLOT_LEN;
/// Bytes of the whole flash the firmware uses.
pub const FLASH_LEN: usize = COUNTER_AT + 2 * ERASE_SIZE;

/// Offset of the commit record within a record sector.
pub const COMMIT_AT: u32 = 0;
/// Size of the commit record.
pub const COMMIT_LEN: usize = 32;
/// Offset of the attempt flag within a record sector.
pub const ATTEMPT_AT: u32 = 32;
/// Offset of the confirm flag within a record sector.
pub const CONFIRM_AT: u32 = 40;
/// Offset of the test flag within a record sector.
pub const TEST_AT: u32 = 48;
/// Size of the attempt, confirm and test flags.
pub const FLAG_LEN: usize = 8;

/// The commit record's magic.
pub const COMMIT_MAGIC: [u8; 4] = *b"HWBR";
/// The commit record's format version.
pub const RECORD_VERSION: u8 = 1;
/// The value of the attempt flag.
pub const ATTEMPT_MAGIC: [u8; FLAG_LEN] = *b"ATTEMPT1";
/// The value of the confirm flag.
pub const CONFIRM_MAGIC: [u8; FLAG_LEN] = *b"CONFIRM1";
/// The value of the test flag.
pub const TEST_MAGIC: [u8; FLAG_LEN] = *b"TESTBOOT";
/// The security counter record's magic.
pub const COUNTER_MAGIC: [u8; 4] = *b"HWSC";
/// Size of a security counter record.
pub const COUNTER_LEN: usize = 24;

const _: () = {
    assert!(SLOT_LEN >= MAX_IMAGE_LEN);
    assert!(FLASH_LEN <= u32::MAX as usize);
    assert!(COMMIT_LEN.is_multiple_of(MAX_WRITE_SIZE) && FLAG_LEN.is_multiple_of(MAX_WRITE_SIZE));
    assert!((TEST_AT as usize) + FLAG_LEN <= ERASE_SIZE);
    assert!(COUNTER_LEN.is_multiple_of(MAX_WRITE_SIZE));
};

/// Offset of security counter copy `copy` (0 or 1; any other is copy 1).
pub const fn counter_sector(copy: usize) -> u32 {
    if copy == 0 {
        COUNTER_AT as u32
    } else {
        (COUNTER_AT + ERASE_SIZE) as u32
    }
}

/// One copy of the security counter: magic `HWSC`, record version, copy number, the
/// value (u64), four zero bytes, CRC-32 of the bytes before it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CounterRecord {
    /// The counter's value: no image with a lower sequence number boots or installs.
    pub value: u64,
}

impl CounterRecord {
    /// The record's bytes for copy `copy`.
    pub fn encode(&self, copy: usize) -> [u8; COUNTER_LEN] {
        let mut r = [0u8; COUNTER_LEN];
        let head = [RECORD_VERSION, copy.min(1) as u8, 0, 0];
        for (dst, src) in r.iter_mut().zip(
            COUNTER_MAGIC
                .iter()
                .chain(&head)
                .chain(&self.value.to_le_bytes()),
        ) {
            *dst = *src;
        }
        let crc = crc32(r.get(..20).unwrap_or(&[]));
        if let Some(dst) = r.get_mut(20..24) {
            dst.copy_from_slice(&crc.to_le_bytes());
        }
        r
    }

    /// Decode copy `copy`: `None` when erased, torn or damaged.
    pub fn decode(bytes: &[u8; COUNTER_LEN], copy: usize) -> Option<CounterRecord> {
        let crc_ok = u32::from_le_bytes(le(bytes, 20)) == crc32(bytes.get(..20).unwrap_or(&[]));
        let head_ok = le::<4>(bytes, 0) == COUNTER_MAGIC
            && le::<4>(bytes, 4) == [RECORD_VERSION, copy.min(1) as u8, 0, 0]
            && le::<4>(bytes, 16) == [0; 4];
        (crc_ok && head_ok).then(|| CounterRecord {
            value: u64::from_le_bytes(le(bytes, 8)),
        })
    }
}

/// Offset of `slot`'s record sector.
pub const fn record_sector(slot: Slot) -> u32 {
    match slot {
        Slot::A => 0,
        Slot::B => ERASE_SIZE as u32,
    }
}

/// Offset of `slot`'s first image byte.
pub const fn slot_start(slot: Slot) -> u32 {
    match slot {
        Slot::A => RECORDS_LEN as u32,
        Slot::B => (RECORDS_LEN + SLOT_LEN) as u32,
    }
}

/// A decoded commit record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Commit {
    /// The image length in bytes.
    pub len: u32,
    /// The image's own CRC-32 (its trailer field), tying the record to the image.
    pub image_crc: u32,
    /// The image's sequence number.
    pub sequence: u64,
}

/// What a record sector's commit field holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommitField {
    /// Erased: nothing committed.
    Erased,
    /// Written but not a valid record (a torn write or damage): nothing committed.
    Broken,
    /// A valid record.
    Valid(Commit),
}

impl Commit {
    /// The record's bytes for `slot`.
    pub fn encode(&self, slot: Slot) -> [u8; COMMIT_LEN] {
        let mut r = [0u8; COMMIT_LEN];
        let fields: [(&mut [u8], &[u8]); 5] = {
            let (magic, rest) = r.split_at_mut(4);
            let (head, rest) = rest.split_at_mut(4);
            let (len, rest) = rest.split_at_mut(4);
            let (crc, rest) = rest.split_at_mut(4);
            let (seq, _) = rest.split_at_mut(8);
            [
                (magic, &COMMIT_MAGIC),
                (head, &[RECORD_VERSION, slot.index() as u8, 0, 0]),
                (len, &self.len.to_le_bytes()),
                (crc, &self.image_crc.to_le_bytes()),
                (seq, &self.sequence.to_le_bytes()),
            ]
        };
        for (dst, src) in fields {
            dst.copy_from_slice(src);
        }
        let crc = crc32(r.get(..28).unwrap_or(&[]));
        if let Some(dst) = r.get_mut(28..32) {
            dst.copy_from_slice(&crc.to_le_bytes());
        }
        r
    }

    /// Decode the commit field of `slot`'s record sector, given the flash's erased value.
    pub fn decode(bytes: &[u8; COMMIT_LEN], slot: Slot, erased: u8) -> CommitField {
        if bytes.iter().all(|&b| b == erased) {
            return CommitField::Erased;
        }
        let crc_ok = u32::from_le_bytes(le(bytes, 28)) == crc32(bytes.get(..28).unwrap_or(&[]));
        let head_ok = le::<4>(bytes, 0) == COMMIT_MAGIC
            && le::<4>(bytes, 4) == [RECORD_VERSION, slot.index() as u8, 0, 0];
        let len = u32::from_le_bytes(le(bytes, 8));
        if !(crc_ok && head_ok) || len as usize > SLOT_LEN {
            return CommitField::Broken;
        }
        CommitField::Valid(Commit {
            len,
            image_crc: u32::from_le_bytes(le(bytes, 12)),
            sequence: u64::from_le_bytes(le(bytes, 16)),
        })
    }
}

/// `N` bytes of `bytes` at `at` (zeros past the end).
fn le<const N: usize>(bytes: &[u8], at: usize) -> [u8; N] {
    bytes
        .get(at..at.saturating_add(N))
        .and_then(|s| s.try_into().ok())
        .unwrap_or([0; N])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_sizes() {
        assert_eq!(SLOT_SECTORS, 111);
        assert_eq!(SLOT_LEN, 454_656);
        assert_eq!(FLASH_LEN, 925_696);
        assert_eq!(counter_sector(1) as usize, FLASH_LEN - ERASE_SIZE);
        assert_eq!(slot_start(Slot::B) as usize, RECORDS_LEN + SLOT_LEN);
    }

    #[test]
    fn commit_records_round_trip_and_damage_is_detected() {
        let c = Commit {
            len: 1680,
            image_crc: 0xdead_beef,
            sequence: 7,
        };
        for slot in Slot::ALL {
            let bytes = c.encode(slot);
            assert_eq!(Commit::decode(&bytes, slot, 0xff), CommitField::Valid(c));
            assert_eq!(Commit::decode(&bytes, slot, 0x00), CommitField::Valid(c));
            // A record for the other slot is not this slot's.
            assert_eq!(
                Commit::decode(&bytes, slot.other(), 0xff),
                CommitField::Broken
            );
            for i in 0..COMMIT_LEN {
                let mut torn = bytes;
                torn[i] ^= 0x01;
                assert_eq!(Commit::decode(&torn, slot, 0xff), CommitField::Broken);
            }
        }
        assert_eq!(
            Commit::decode(&[0xff; 32], Slot::A, 0xff),
            CommitField::Erased
        );
        assert_eq!(Commit::decode(&[0; 32], Slot::A, 0), CommitField::Erased);
        assert_eq!(Commit::decode(&[0; 32], Slot::A, 0xff), CommitField::Broken);
    }

    #[test]
    fn counter_records_round_trip_and_damage_is_detected() {
        let c = CounterRecord { value: 11 };
        for copy in [0, 1] {
            let bytes = c.encode(copy);
            assert_eq!(CounterRecord::decode(&bytes, copy), Some(c));
            assert_eq!(CounterRecord::decode(&bytes, 1 - copy), None);
            for i in 0..COUNTER_LEN {
                let mut torn = bytes;
                torn[i] ^= 0x80;
                assert_eq!(CounterRecord::decode(&torn, copy), None);
            }
        }
        assert_eq!(CounterRecord::decode(&[0xff; COUNTER_LEN], 0), None);
        assert_eq!(CounterRecord::decode(&[0; COUNTER_LEN], 0), None);
    }
}
