//! Boot selection: which slot's image the firmware drives with (MCUboot's test, confirm,
//! revert, on the layout of [`crate::layout`]).
//!
//! For each slot, [`scan_slot`] reads the commit record and, if there is one, the image,
//! and validates it in full (SHA-256, key hash and Ed25519 signature against the firmware's key,
//! contents):
//!
//! | commit | image | test | attempt | confirm | state |
//! | --- | --- | --- | --- | --- | --- |
//! | erased or broken | | | | | `Empty` / `Incomplete` |
//! | valid | fails validation | | | | `Invalid` (never booted) |
//! | valid | valid | erased | erased | not magic | `Staged`: uploaded, never boots until marked |
//! | valid | valid | written | erased | not magic | `Pending`: the next boot tests it |
//! | valid | valid | | written | not magic | `Attempted`: tested and not confirmed, so reverted |
//! | valid | valid | | | magic | `Confirmed` |
//!
//! A valid image whose sequence number is below the security counter
//! ([`crate::counter`]) is `Revoked`, whatever its flags. [`boot`] then boots the
//! `Confirmed` or `Pending` slot with the highest sequence number. A `Pending` slot gets its
//! attempt flag written *before* it runs, so if it never confirms (a failed self-test, a
//! crash, a power cut) the next boot finds it `Attempted` and goes back to the other slot.
//! A `Confirmed` image above the counter raises it before it runs. With no bootable slot
//! the firmware drives the [`Fallback`](crate::fallback::Fallback) policy and says so
//! ([`Boot::Fallback`]).
//!
//! The chosen image is left in the caller's buffer (`image_len` bytes), validated.

use embedded_storage::nor_flash::{NorFlash, ReadNorFlash};
use hwirl_core::image::{ImageError, PublicKey, ValidImage};
use hwirl_core::wire::{Boot, STYLE_LEN, Slot, SlotState};

use crate::counter;
use crate::firmware::identity::{ImageId, image_id};
use crate::layout::{
    self, ATTEMPT_AT, ATTEMPT_MAGIC, COMMIT_AT, COMMIT_LEN, CONFIRM_AT, CONFIRM_MAGIC, Commit,
    CommitField, FLAG_LEN, TEST_AT, TEST_MAGIC,
};

/// What the firmware needs to know about its hardware and its build.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Platform {
    /// The public key images must be signed with.
    pub key: PublicKey,
    /// The flash's erased byte value (0xFF for most NOR flash, 0x00 for some).
    pub erased: u8,
}

/// The result of a boot.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BootOutcome {
    /// What runs.
    pub boot: Boot,
    /// What each slot holds (index 0 is A).
    pub slots: [SlotState; 2],
    /// Length of the booted image, which is in the caller's buffer (0 for the fallback).
    pub image_len: usize,
    /// The security counter after the boot: no image below it boots or installs.
    pub counter: u64,
    /// The identities of the images in slots A and B (`None`: no valid image), from the
    /// boot's scan, which validated them.
    pub ids: [Option<ImageId>; 2],
}

impl BootOutcome {
    /// The booted slot, if an image runs.
    pub fn slot(&self) -> Option<Slot> {
        match self.boot {
            Boot::Image { slot, .. } => Some(slot),
            Boot::Fallback => None,
        }
    }

    /// The booted image's sequence number, if an image runs.
    pub fn sequence(&self) -> Option<u64> {
        match self.boot {
            Boot::Image { sequence, .. } => Some(sequence),
            Boot::Fallback => None,
        }
    }
}

/// A scanned slot: its state and, when it validated, its image length and style.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SlotScan {
    /// The state.
    pub state: SlotState,
    /// The image length (0 unless the image validated).
    pub len: usize,
    /// The style name (empty unless the image validated).
    pub style: heapless::String<STYLE_LEN>,
    /// The image's identity (`None` unless the image validated and its commit record
    /// describes it).
    pub id: Option<ImageId>,
}

/// Read `slot`'s commit record.
pub fn read_commit<F: ReadNorFlash>(
    flash: &mut F,
    slot: Slot,
    erased: u8,
) -> Result<CommitField, F::Error> {
    let mut r = [0u8; COMMIT_LEN];
    flash.read(
        layout::record_sector(slot).saturating_add(COMMIT_AT),
        &mut r,
    )?;
    Ok(Commit::decode(&r, slot, erased))
}

fn read_flag<F: ReadNorFlash>(flash: &mut F, slot: Slot, at: u32) -> Result<[u8; 8], F::Error> {
    let mut f = [0u8; FLAG_LEN];
    flash.read(layout::record_sector(slot).saturating_add(at), &mut f)?;
    Ok(f)
}

/// Scan one slot (see the module docs, without the security counter), loading its image
/// into `buf`.
pub fn scan_slot<F: ReadNorFlash>(
    flash: &mut F,
    slot: Slot,
    platform: &Platform,
    buf: &mut [u8],
) -> Result<SlotScan, F::Error> {
    let scan = |state| SlotScan {
        state,
        len: 0,
        style: heapless::String::new(),
        id: None,
    };
    let commit = match read_commit(flash, slot, platform.erased)? {
        CommitField::Valid(c) => c,
        CommitField::Erased | CommitField::Broken => {
            let mut head = [0u8; 16];
            flash.read(layout::slot_start(slot), &mut head)?;
            let empty = head.iter().all(|&b| b == platform.erased);
            return Ok(scan(if empty {
                SlotState::Empty
            } else {
                SlotState::Incomplete
            }));
        }
    };
    let len = commit.len as usize;
    let Some(image) = buf.get_mut(..len) else {
        return Ok(scan(SlotState::Invalid {
            error: ImageError::TooLong,
        }));
    };
    flash.read(layout::slot_start(slot), image)?;
    let valid = match ValidImage::validate(image, &platform.key) {
        Ok(v) => v,
        Err(error) => return Ok(scan(SlotState::Invalid { error })),
    };
    if valid.sequence() != commit.sequence || valid.crc() != commit.image_crc {
        // A record that does not describe this image: not committed.
        return Ok(scan(SlotState::Incomplete));
    }
    let sequence = valid.sequence();
    let mut style = heapless::String::new();
    // A valid image's style name is 1..=16 ASCII characters: it always fits.
    let _ = style.push_str(valid.style_name());
    let confirmed = read_flag(flash, slot, CONFIRM_AT)? == CONFIRM_MAGIC;
    let written = |f: [u8; FLAG_LEN]| f.iter().any(|&b| b != platform.erased);
    let attempted = written(read_flag(flash, slot, ATTEMPT_AT)?);
    let tested = written(read_flag(flash, slot, TEST_AT)?);
    let state = if confirmed {
        SlotState::Confirmed { sequence }
    } else if attempted {
        SlotState::Attempted { sequence }
    } else if tested {
        SlotState::Pending { sequence }
    } else {
        SlotState::Staged { sequence }
    };
    Ok(SlotScan {
        state,
        len,
        style,
        id: Some(image_id(&valid)),
    })
}

/// The sequence number of a bootable slot state.
const fn bootable(state: SlotState) -> Option<u64> {
    match state {
        SlotState::Confirmed { sequence } | SlotState::Pending { sequence } => Some(sequence),
        _ => None,
    }
}

/// A valid image's state below the security counter `counter`: revoked.
pub const fn against_counter(state: SlotState, counter: u64) -> SlotState {
    match state.sequence() {
        Some(sequence) if sequence < counter => SlotState::Revoked { sequence, counter },
        _ => state,
    }
}

/// Boot: read the security counter, scan both slots, pick the bootable one with the
/// highest sequence number, write its attempt flag if it is `Pending` (or raise the
/// counter to it if it is `Confirmed` above it), and leave its image in `buf`.
///
/// # Errors
/// A flash error while reading the slots or writing the attempt flag or the counter.
pub fn boot<F: NorFlash>(
    flash: &mut F,
    platform: &Platform,
    buf: &mut [u8],
) -> Result<BootOutcome, F::Error> {
    const { assert!(F::WRITE_SIZE <= layout::MAX_WRITE_SIZE) };
    const { assert!(layout::MAX_WRITE_SIZE.is_multiple_of(F::WRITE_SIZE)) };
    const { assert!(F::ERASE_SIZE == layout::ERASE_SIZE) };
    // Scan the slot with the lower recorded sequence first, so that the likely winner is
    // the one left in the buffer.
    let seq = |c: CommitField| match c {
        CommitField::Valid(c) => Some(c.sequence),
        _ => None,
    };
    let a = seq(read_commit(flash, Slot::A, platform.erased)?);
    let b = seq(read_commit(flash, Slot::B, platform.erased)?);
    let order = if a > b {
        [Slot::B, Slot::A]
    } else {
        [Slot::A, Slot::B]
    };
    let [first, last] = order;
    let mut counter = counter::read(flash)?.value;
    let mut first_scan = scan_slot(flash, first, platform, buf)?;
    let mut last_scan = scan_slot(flash, last, platform, buf)?;
    first_scan.state = against_counter(first_scan.state, counter);
    last_scan.state = against_counter(last_scan.state, counter);
    let mut slots = [SlotState::Empty; 2];
    for (slot, s) in [(first, &first_scan), (last, &last_scan)] {
        if let Some(dst) = slots.get_mut(slot.index()) {
            *dst = s.state;
        }
    }
    let mut ids = [None, None];
    for (slot, s) in [(first, &first_scan), (last, &last_scan)] {
        if let Some(dst) = ids.get_mut(slot.index()) {
            dst.clone_from(&s.id);
        }
    }
    let winner = match (bootable(first_scan.state), bootable(last_scan.state)) {
        (None, None) => None,
        (Some(f), Some(l)) if f > l => Some((first, first_scan)),
        (Some(_), None) => Some((first, first_scan)),
        _ => Some((last, last_scan)),
    };
    let Some((slot, scan)) = winner else {
        return Ok(BootOutcome {
            boot: Boot::Fallback,
            slots,
            image_len: 0,
            counter,
            ids,
        });
    };
    let scan = if slot == last {
        scan
    } else {
        // The winner was scanned first: load it again (and validate it again).
        let mut again = scan_slot(flash, slot, platform, buf)?;
        again.state = against_counter(again.state, counter);
        again
    };
    let Some(sequence) = bootable(scan.state) else {
        // Changed between two reads: nothing safe to boot.
        return Ok(BootOutcome {
            boot: Boot::Fallback,
            slots,
            image_len: 0,
            counter,
            ids,
        });
    };
    let confirmed = matches!(scan.state, SlotState::Confirmed { .. });
    if !confirmed {
        // Test boot: mark the attempt first, so an image that never confirms is reverted.
        flash.write(
            layout::record_sector(slot).saturating_add(ATTEMPT_AT),
            &ATTEMPT_MAGIC,
        )?;
        if let Some(dst) = slots.get_mut(slot.index()) {
            *dst = SlotState::Attempted { sequence };
        }
    } else if sequence > counter {
        // Confirmed, but a power cut came before the counter was raised: raise it now.
        counter = counter::raise(flash, sequence)?;
        for s in &mut slots {
            *s = against_counter(*s, counter);
        }
    }
    Ok(BootOutcome {
        boot: Boot::Image {
            slot,
            sequence,
            style: scan.style,
            confirmed,
        },
        slots,
        image_len: scan.len,
        counter,
        ids,
    })
}

/// Confirm the image in `slot` (after a successful self-test, or over SMP): write its
/// confirm flag. Returns whether the flag now reads as confirmed (false if the field was
/// already written with something else, which a write cannot fix: the next boot reverts).
/// The caller raises the security counter ([`counter::raise`]) when the image runs.
///
/// # Errors
/// A flash error.
pub fn confirm<F: NorFlash>(flash: &mut F, slot: Slot, erased: u8) -> Result<bool, F::Error> {
    write_flag(flash, slot, CONFIRM_AT, &CONFIRM_MAGIC, erased)
}

/// Mark the staged image in `slot` for a test boot (MCUmgr's "test"): write its test flag.
/// Returns whether the flag now reads as written.
///
/// # Errors
/// A flash error.
pub fn mark_test<F: NorFlash>(flash: &mut F, slot: Slot, erased: u8) -> Result<bool, F::Error> {
    let field = read_flag(flash, slot, TEST_AT)?;
    if field.iter().any(|&b| b != erased) {
        // Written already (a torn write reads as marked, as a torn attempt flag does).
        return Ok(true);
    }
    write_flag(flash, slot, TEST_AT, &TEST_MAGIC, erased)
}

/// Write the write-once flag at `at` of `slot`'s record sector to `magic` unless it is
/// there; false when the field holds something else.
fn write_flag<F: NorFlash>(
    flash: &mut F,
    slot: Slot,
    at: u32,
    magic: &[u8; FLAG_LEN],
    erased: u8,
) -> Result<bool, F::Error> {
    let field = read_flag(flash, slot, at)?;
    if field == *magic {
        return Ok(true);
    }
    if field.iter().any(|&b| b != erased) {
        return Ok(false);
    }
    flash.write(layout::record_sector(slot).saturating_add(at), magic)?;
    Ok(read_flag(flash, slot, at)? == *magic)
}
