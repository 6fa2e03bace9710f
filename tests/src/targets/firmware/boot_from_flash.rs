//! [`boot_from_flash`](super::boot_from_flash): arbitrary flash contents -> boot
//! selection, checked against an independent reading of the flash.

use super::*;

/// Bytes of each record sector an input may set (the commit record, attempt, confirm
/// and test).
pub const RECORD_WINDOW: usize = 56;
/// Bytes of each slot an input may set (a policy-only image and some).
pub const SLOT_WINDOW: usize = 1792;

/// The flash ranges a [`boot_from_flash`] input overlays, in order: the records of A and
/// B, then the first bytes of slots A and B.
pub fn boot_window() -> [Range<usize>; 4] {
    let rec = |s| record_sector(s) as usize..record_sector(s) as usize + RECORD_WINDOW;
    let slot = |s| slot_start(s) as usize..slot_start(s) as usize + SLOT_WINDOW;
    [rec(Slot::A), rec(Slot::B), slot(Slot::A), slot(Slot::B)]
}

/// Config bit of a [`boot_from_flash`] input: rewrite each slot's image CRC (at the length
/// its commit record names) and the record's copy of it.
pub const REPAIR_IMAGES: u8 = 0x20;
/// Config bit: rewrite each commit record's own CRC.
pub const RESEAL_RECORDS: u8 = 0x40;

/// The layout of a [`boot_from_flash`] input. Byte 0: bits 0-2 the flash model
/// ([`Model::from_bits`]); bits 3-4 the flash underneath (0 erased, 1 the old image, 2-3
/// the old and the new one); [`REPAIR_IMAGES`]; [`RESEAL_RECORDS`]. The rest replaces
/// the flash bytes of [`boot_window`], in order (the flash underneath shows where the
/// input ends).
pub fn boot_input(model: Model, base: Base, flags: u8, window: &[u8]) -> Vec<u8> {
    let base = match base {
        Base::Erased => 0,
        Base::Old => 1,
        Base::OldAndNew => 2,
    };
    let mut out = vec![model.bits() | base << 3 | flags];
    out.extend_from_slice(window);
    out
}

/// The bytes of [`boot_window`] in `contents`.
pub fn window_of(contents: &[u8]) -> Vec<u8> {
    boot_window()
        .into_iter()
        .flat_map(|r| contents[r].to_vec())
        .collect()
}

/// Arbitrary flash contents -> boot selection (layout: [`boot_input`]). Never a panic,
/// and, checked against an independent reading of the flash (the commit record, the
/// image validated with [`ValidImage::validate`] and the firmware's key, the test, attempt
/// and confirm flags, the security counter's two copies):
///
/// * boot on a healthy flash succeeds;
/// * it boots a slot that reads as bootable, with the highest sequence among those, whose
///   image validates and is the one left in the buffer; or the fallback when no slot is
///   bootable;
/// * it boots nothing below the security counter;
/// * it writes nothing but the attempt flag of a test boot, or the security counter when a
///   confirmed image above it boots (which it then raises to that image);
/// * the slot states it reports agree with the reading;
/// * booting again boots the same confirmed image, or reverts a test boot that was not
///   confirmed (never boots it twice).
pub fn boot_from_flash(data: &[u8]) {
    let mut input = Bytes::new(data);
    let config = input.u8();
    let model = Model::from_bits(config);
    let base = match (config >> 3) & 3 {
        0 => Base::Erased,
        1 => Base::Old,
        _ => Base::OldAndNew,
    };
    let mut contents = template(model, base).to_vec();
    let mut overlay = input.rest().iter();
    'fill: for range in boot_window() {
        for b in &mut contents[range] {
            match overlay.next() {
                Some(&v) => *b = v,
                None => break 'fill,
            }
        }
    }
    if config & REPAIR_IMAGES != 0 {
        for slot in Slot::ALL {
            repair_image(&mut contents, slot);
        }
    }
    if config & RESEAL_RECORDS != 0 {
        for slot in Slot::ALL {
            let rec = record_sector(slot) as usize;
            let crc = crc32(&contents[rec..rec + 28]);
            contents[rec + 28..rec + 32].copy_from_slice(&crc.to_le_bytes());
        }
    }
    with_write_size!(model.write_size, boot_twice(model, contents))
}

/// Give the image in `slot` (at the length its commit record names) a correct SHA256 TLV
/// (when its container reads), and copy the image's CRC-32 into the record.
fn repair_image(contents: &mut [u8], slot: Slot) {
    let rec = record_sector(slot) as usize;
    let len = u32::from_le_bytes(contents[rec + 8..rec + 12].try_into().expect("4 bytes")) as usize;
    if len > SLOT_LEN {
        return;
    }
    let start = slot_start(slot) as usize;
    let image = &mut contents[start..start + len];
    if let Ok(header) = ImageHeader::read(image) {
        let at = header.hashed_len();
        let hash = sha256(&image[..at]);
        // The SHA256 TLV as hwirl writes it: first, after the 4-byte info and entry header.
        if let Some(value) = image.get_mut(at + 8..at + 40) {
            value.copy_from_slice(&hash);
        }
    }
    let crc = crc32(&contents[start..start + len]).to_le_bytes();
    contents[rec + 12..rec + 16].copy_from_slice(&crc);
}

/// A slot as an independent reading of the flash finds it bootable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Bootable {
    sequence: u64,
    len: usize,
    confirmed: bool,
}

/// The security counter as an independent reading finds it: the higher valid copy.
fn read_counter(contents: &[u8]) -> u64 {
    (0..2)
        .filter_map(|copy| {
            let at = counter_sector(copy) as usize;
            let r: [u8; COUNTER_LEN] = contents[at..at + COUNTER_LEN].try_into().expect("24");
            CounterRecord::decode(&r, copy).map(|c| c.value)
        })
        .max()
        .unwrap_or(0)
}

/// A valid image in `slot` the firmware may boot: committed, valid, confirmed or marked
/// for a test and not attempted, and not below `counter`.
fn read_slot(contents: &[u8], slot: Slot, platform: &Platform, counter: u64) -> Option<Bootable> {
    let rec = record_sector(slot) as usize;
    let at = |offset: u32, len: usize| {
        let start = rec + offset as usize;
        &contents[start..start + len]
    };
    let record: [u8; COMMIT_LEN] = at(COMMIT_AT, COMMIT_LEN).try_into().expect("32 bytes");
    let CommitField::Valid(commit) = Commit::decode(&record, slot, platform.erased) else {
        return None;
    };
    let len = commit.len as usize;
    if len > MAX_IMAGE_LEN {
        return None;
    }
    let start = slot_start(slot) as usize;
    let image = ValidImage::validate(&contents[start..start + len], &platform.key).ok()?;
    if image.sequence() != commit.sequence || image.crc() != commit.image_crc {
        return None;
    }
    let confirmed = at(CONFIRM_AT, FLAG_LEN) == CONFIRM_MAGIC;
    let written = |offset| at(offset, FLAG_LEN).iter().any(|&b| b != platform.erased);
    let (attempted, tested) = (written(ATTEMPT_AT), written(TEST_AT));
    (commit.sequence >= counter && (confirmed || (tested && !attempted))).then_some(Bootable {
        sequence: commit.sequence,
        len,
        confirmed,
    })
}

fn boot_twice<const W: usize>(model: Model, contents: Vec<u8>) {
    let first = boot_checked::<W>(model, contents);
    let second = boot_checked::<W>(model, first.1);
    match (first.0.boot, second.0.boot) {
        (Boot::Fallback, b) => assert_eq!(b, Boot::Fallback),
        (
            Boot::Image {
                slot,
                sequence,
                confirmed: true,
                ..
            },
            b,
        ) => assert!(
            matches!(b, Boot::Image { slot: s, sequence: q, confirmed: true, .. }
                if s == slot && q == sequence),
            "a confirmed boot changed on the next boot: {b:?}"
        ),
        (
            Boot::Image {
                slot,
                confirmed: false,
                ..
            },
            b,
        ) => assert!(
            !matches!(b, Boot::Image { slot: s, .. } if s == slot),
            "a test boot that was not confirmed booted again: {b:?}"
        ),
    }
}

/// Boot from `contents`, check it against the independent reading; returns the outcome
/// and the flash afterwards.
fn boot_checked<const W: usize>(model: Model, contents: Vec<u8>) -> (BootOutcome, Vec<u8>) {
    let platform = platform(model.erased);
    let counter = read_counter(&contents);
    let reading = Slot::ALL.map(|s| read_slot(&contents, s, &platform, counter));
    let mut flash = SimFlash::<W>::from_bytes(contents.clone(), model.erased, 1);
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let outcome = boot::boot(&mut flash, &platform, &mut buf).expect("boot of a healthy flash");
    let best = reading.iter().flatten().map(|r| r.sequence).max();
    let mut expected = contents;
    match &outcome.boot {
        Boot::Fallback => {
            assert_eq!(best, None, "fallback although {reading:?}");
            assert_eq!(outcome.image_len, 0);
        }
        Boot::Image {
            slot,
            sequence,
            style,
            confirmed,
        } => {
            let r = reading[slot.index()]
                .unwrap_or_else(|| panic!("booted slot {slot}, which is not bootable"));
            assert_eq!(Some(*sequence), best, "not the highest: {reading:?}");
            assert_eq!((r.sequence, r.confirmed), (*sequence, *confirmed));
            assert_eq!(outcome.image_len, r.len);
            let start = slot_start(*slot) as usize;
            let image = &expected[start..start + r.len];
            assert_eq!(&buf[..r.len], image, "the buffer holds another image");
            let valid = ValidImage::validate(image, &platform.key).expect("checked above");
            assert_eq!(valid.style_name(), style.as_str());
            if !confirmed {
                let at = record_sector(*slot) as usize + ATTEMPT_AT as usize;
                expected[at..at + FLAG_LEN].copy_from_slice(&ATTEMPT_MAGIC);
            }
        }
    }
    // The counter: raised to a confirmed image above it, else untouched.
    let raised = match outcome.boot {
        Boot::Image {
            sequence,
            confirmed: true,
            ..
        } if sequence > counter => Some(sequence),
        _ => None,
    };
    assert_eq!(outcome.counter, raised.unwrap_or(counter));
    assert_eq!(read_counter(flash.contents()), outcome.counter);
    let counters = counter_sector(0) as usize..FLASH_LEN;
    if raised.is_some() {
        expected[counters.clone()].copy_from_slice(&flash.contents()[counters]);
    }
    assert!(
        flash.contents() == expected.as_slice(),
        "boot wrote more than the attempt flag and the counter"
    );
    for slot in Slot::ALL {
        let state = outcome.slots[slot.index()];
        let booted = outcome.slot() == Some(slot);
        let want = reading[slot.index()].map(|r| match (r.confirmed, booted) {
            // Bootable before the boot, below the counter the boot raised.
            _ if r.sequence < outcome.counter => SlotState::Revoked {
                sequence: r.sequence,
                counter: outcome.counter,
            },
            (true, _) => SlotState::Confirmed {
                sequence: r.sequence,
            },
            (false, true) => SlotState::Attempted {
                sequence: r.sequence,
            },
            (false, false) => SlotState::Pending {
                sequence: r.sequence,
            },
        });
        match want {
            Some(w) => assert_eq!(state, w, "slot {slot}"),
            None => assert!(
                !matches!(
                    state,
                    SlotState::Confirmed { .. } | SlotState::Pending { .. }
                ),
                "slot {slot} reported {state:?} but is not bootable"
            ),
        }
    }
    (outcome, expected)
}
