//! The receiving side of an SMP image upload ([`hwirl_core::wire::smp::Upload`]): a state
//! machine that turns upload chunks into flash operations.
//!
//! ```text
//!            off 0, len, sha (erase record, erase sectors)
//! [no upload] -------------------------------------------> [receiving slot, len, sha, next]
//!      ^                                                      | chunk at next: write whole words, next += n
//!      |   next == len: sha, validate, counter, commit        | chunk below or beyond next: answer next
//!      +------------------------------------------------------+ off 0 with the same sha: answer next (resume)
//! ```
//!
//! An upload goes into the slot that is not running; when the fallback runs, into the
//! slot of least worth ([`SlotState::worth`]), so an image this firmware refuses (say,
//! one signed for another key) is never erased while an empty slot is free. The start
//! erases that slot's record sector (so a half-written slot can never look committed),
//! then the sectors the image needs. The last chunk reads the slot back and checks the
//! SHA-256 announced at the start, validates the image in full against the firmware's
//! key, and refuses an image whose sequence number (its security counter, at most
//! [`MAX_SEQUENCE`](hwirl_core::wire::MAX_SEQUENCE) by the image format) is not above the
//! running one, or is below the persistent security counter ([`crate::counter`]) whatever
//! runs; only then does it write the commit record, as the last write of the upload. A
//! committed image is staged: it boots only once an image state write marks it for a
//! test (or confirms it), as MCUmgr defines it.
//!
//! An upload belongs to the client that began it until it completes or that client has
//! been silent for [`SESSION_IDLE_US`]; another client is answered busy meanwhile. The
//! session lives in RAM: it survives a lost link (the client resumes with the same
//! `sha` from the offset the firmware answers), not a reset. Upload starts draw their
//! erases from a budget ([`crate::wear`]): one it cannot pay for is refused busy.

use core::fmt;

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::image::{ImageError, ImageVersion, ValidImage};
use hwirl_core::wire::smp::Upload;
use hwirl_core::wire::{Boot, Digest, ImageHasher, Slot, SlotState};

use crate::boot::{BootOutcome, Platform};
use crate::layout::{self, COMMIT_AT, Commit, ERASE_SIZE, MAX_WRITE_SIZE, SLOT_LEN};
use crate::wear::{EraseBudget, start_sectors};

/// What the firmware answers when its flash reports an error.
pub const FLASH_ERROR: &str = "flash error on the vehicle";

/// How long an upload stays its client's while that client is silent (10 s).
pub const SESSION_IDLE_US: u64 = 10_000_000;

/// Who sent a request: a transport's name for a client (a UDP peer address, a serial
/// port), compared for equality only.
pub type ClientId = u64;

/// An upload being received.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Session {
    /// The slot being written.
    pub slot: Slot,
    /// The image length.
    pub len: u32,
    /// The announced SHA-256, if the client sent one (without it no resume).
    pub digest: Option<Digest>,
    /// The next offset expected.
    pub next: u32,
    /// The client the upload belongs to.
    pub owner: ClientId,
    /// When that client was last heard, in microseconds.
    pub last_us: u64,
}

/// Why an upload was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// The image does not fit a slot (or is empty).
    TooLong {
        /// The largest image a slot holds.
        max: u32,
    },
    /// A chunk without an upload (start at offset 0 with the length).
    NoSession,
    /// Another client's upload is in progress.
    Busy,
    /// The received bytes do not have the announced SHA-256.
    Digest,
    /// The image fails validation (CRC, signature, contents): never booted.
    Image(ImageError),
    /// The image's sequence number is not above the running image's.
    Stale {
        /// The running image's sequence number.
        booted: u64,
    },
    /// An upload with `upgrade: true` of an image whose version is not above the running
    /// image's (Zephyr's rule for `upgrade`).
    NotNewer {
        /// The image's version.
        version: ImageVersion,
        /// The running image's version.
        running: ImageVersion,
    },
    /// The image's sequence number is below the security counter (a rollback).
    Revoked {
        /// The security counter.
        counter: u64,
    },
    /// The upload start would erase more than the erase budget holds now ([`crate::wear`]).
    RateLimited {
        /// Milliseconds until it does.
        wait_ms: u64,
    },
    /// The flash reported an error.
    Flash,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::TooLong { max } => {
                write!(f, "image length must be 1 to {max} bytes (a slot)")
            }
            Refusal::NoSession => f.write_str("no upload in progress: start at offset 0"),
            Refusal::Busy => f.write_str("another client's upload is in progress"),
            Refusal::Digest => f.write_str("received bytes do not match the announced sha"),
            Refusal::Image(e) => write!(f, "image refused: {e}"),
            Refusal::Stale { booted } => write!(
                f,
                "image sequence number is not above the running image's ({booted})"
            ),
            Refusal::NotNewer { version, running } => write!(
                f,
                "upgrade: version {version} is not newer than the running {running}"
            ),
            Refusal::Revoked { counter } => write!(
                f,
                "image sequence number is below the security counter ({counter}): a rollback"
            ),
            Refusal::RateLimited { wait_ms } => write!(
                f,
                "upload starts are rate-limited (flash wear): retry in {wait_ms} ms"
            ),
            Refusal::Flash => f.write_str(FLASH_ERROR),
        }
    }
}

/// What a chunk led to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// Accepted (or not needed); the next offset expected.
    Next(u32),
    /// The whole image is in, valid and committed to `slot` (staged); the image is in
    /// the buffer.
    Committed {
        /// The slot written.
        slot: Slot,
        /// The image length.
        len: u32,
        /// The image's sequence number.
        sequence: u64,
        /// Whether a `sha` was announced (and matched).
        matched: bool,
    },
    /// Refused; any upload in progress is dropped unless it is another client's.
    Refused(Refusal),
}

/// The upload state machine (see the module docs).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Updater {
    session: Option<Session>,
    /// The last upload that completed (length and sha), so that a chunk sent again after
    /// its answer was lost is answered "complete", not refused.
    done: Option<(u32, Option<Digest>)>,
    /// A slot erased by an upload start since [`Updater::take_erased`] last asked.
    erased: Option<Slot>,
    /// What upload starts may erase ([`crate::wear`]); kept through a reboot.
    budget: EraseBudget,
}

/// Bytes read from flash at a time while hashing.
const READ_BLOCK: usize = 256;

/// The slot an upload overwrites: the one not running, or the one of least worth when
/// the fallback runs.
pub fn target_slot(running: &Boot, slots: &[SlotState; 2]) -> Slot {
    match running {
        Boot::Image { slot, .. } => slot.other(),
        Boot::Fallback => {
            let [a, b] = *slots;
            if b.worth() < a.worth() {
                Slot::B
            } else {
                Slot::A
            }
        }
    }
}

impl Updater {
    /// No upload.
    pub const fn new() -> Updater {
        Updater {
            session: None,
            done: None,
            erased: None,
            budget: EraseBudget::new(),
        }
    }

    /// The state machine after a reboot: no upload, the erase budget as it was.
    pub const fn rebooted(&self) -> Updater {
        Updater {
            budget: self.budget,
            ..Updater::new()
        }
    }

    /// The slot an upload start erased since the last call, if any: whatever it held is
    /// gone (what the slot table must say).
    pub fn take_erased(&mut self) -> Option<Slot> {
        self.erased.take()
    }

    /// The upload being received, if any.
    pub const fn session(&self) -> Option<&Session> {
        self.session.as_ref()
    }

    /// Whether `client` may act on the upload now (it is its own, or there is none, or
    /// its owner has been silent too long).
    pub fn free_for(&self, client: ClientId, now_us: u64) -> bool {
        self.session.is_none_or(|s| {
            s.owner == client || now_us.saturating_sub(s.last_us) >= SESSION_IDLE_US
        })
    }

    /// Forget the upload (an erase).
    pub fn clear(&mut self) {
        self.session = None;
        self.done = None;
    }

    /// Handle one upload chunk from `client` at `now_us`. `booted` is what booted (the
    /// running image, the slot states, the security counter); `buf` is the image buffer
    /// (its length bounds the image length): the last chunk reads the image into it to
    /// validate it.
    #[allow(clippy::too_many_arguments)]
    pub fn upload<F: NorFlash>(
        &mut self,
        u: &Upload<'_>,
        client: ClientId,
        now_us: u64,
        flash: &mut F,
        platform: &Platform,
        booted: &BootOutcome,
        buf: &mut [u8],
    ) -> Step {
        let (running, slots) = (&booted.boot, &booted.slots);
        const { assert!(F::WRITE_SIZE <= MAX_WRITE_SIZE) };
        if !self.free_for(client, now_us) {
            return Step::Refused(Refusal::Busy);
        }
        if self.session.is_none()
            && let Some((len, sha)) = self.done
        {
            // A retransmission of the completed upload's chunk: it is complete.
            let same_start = u.off == 0 && u.len == Some(len) && sha.is_some() && u.sha == sha;
            if same_start || (u.off > 0 && u.off <= len && u.len.is_none()) {
                return Step::Next(len);
            }
        }
        if u.off == 0
            && let Some(len) = u.len
        {
            let resume = self
                .session
                .is_some_and(|s| s.digest.is_some() && s.digest == u.sha && s.len == len);
            if !resume
                && let Err(r) = self.begin(len, u.sha, client, now_us, flash, running, slots, buf)
            {
                self.session = None;
                return Step::Refused(r);
            }
        }
        let Some(s) = self.session.as_mut() else {
            return Step::Refused(Refusal::NoSession);
        };
        s.owner = client;
        s.last_us = now_us;
        if let Err(r) = chunk(s, u.off, u.data, flash, platform) {
            // A failed write may have left words half-written: start over.
            self.session = None;
            return Step::Refused(r);
        }
        if s.next < s.len {
            return Step::Next(s.next);
        }
        let s = *s;
        // Any outcome below ends the upload: the next start erases and begins again.
        self.session = None;
        match finish(&s, flash, platform, booted, buf) {
            Ok(sequence) => {
                self.done = Some((s.len, s.digest));
                Step::Committed {
                    slot: s.slot,
                    len: s.len,
                    sequence,
                    matched: s.digest.is_some(),
                }
            }
            Err(r) => Step::Refused(r),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn begin<F: NorFlash>(
        &mut self,
        len: u32,
        digest: Option<Digest>,
        client: ClientId,
        now_us: u64,
        flash: &mut F,
        running: &Boot,
        slots: &[SlotState; 2],
        buf: &[u8],
    ) -> Result<(), Refusal> {
        let max = SLOT_LEN.min(buf.len());
        if len == 0 || len as usize > max {
            return Err(Refusal::TooLong { max: max as u32 });
        }
        if let Err(wait_us) = self.budget.take(start_sectors(len), now_us) {
            return Err(Refusal::RateLimited {
                wait_ms: wait_us.div_ceil(1000),
            });
        }
        self.session = None;
        self.done = None;
        let slot = target_slot(running, slots);
        self.erased = Some(slot);
        erase_slot(flash, slot, len as usize)?;
        self.session = Some(Session {
            slot,
            len,
            digest,
            next: 0,
            owner: client,
            last_us: 0,
        });
        Ok(())
    }
}

/// Erase `slot`'s record sector, then the sectors `len` image bytes need.
///
/// # Errors
/// A flash error ([`Refusal::Flash`]).
pub fn erase_slot<F: NorFlash>(flash: &mut F, slot: Slot, len: usize) -> Result<(), Refusal> {
    let record = layout::record_sector(slot);
    let start = layout::slot_start(slot);
    let sectors = len.min(SLOT_LEN).div_ceil(ERASE_SIZE);
    let end = start.saturating_add(sectors.saturating_mul(ERASE_SIZE) as u32);
    flash
        .erase(record, record.saturating_add(ERASE_SIZE as u32))
        .and_then(|()| flash.erase(start, end))
        .map_err(|_| Refusal::Flash)
}

/// Erase `slot` (its record sector and image sectors) for an SMP erase, skipping sectors
/// that read as erased already (a whole slot takes a while on a real chip too).
///
/// # Errors
/// A flash error ([`Refusal::Flash`]).
pub fn erase_used<F: NorFlash>(flash: &mut F, slot: Slot, erased: u8) -> Result<(), Refusal> {
    let sectors = core::iter::once(layout::record_sector(slot)).chain(
        (0..layout::SLOT_SECTORS)
            .map(|i| layout::slot_start(slot).saturating_add(i.saturating_mul(ERASE_SIZE) as u32)),
    );
    let mut block = [0u8; READ_BLOCK];
    for start in sectors {
        let mut used = false;
        for k in 0..ERASE_SIZE / READ_BLOCK {
            let at = start.saturating_add(k.saturating_mul(READ_BLOCK) as u32);
            flash.read(at, &mut block).map_err(|_| Refusal::Flash)?;
            if block.iter().any(|&b| b != erased) {
                used = true;
                break;
            }
        }
        if used {
            flash
                .erase(start, start.saturating_add(ERASE_SIZE as u32))
                .map_err(|_| Refusal::Flash)?;
        }
    }
    Ok(())
}

/// Check and commit a fully received image; returns its sequence number.
fn finish<F: NorFlash>(
    s: &Session,
    flash: &mut F,
    platform: &Platform,
    booted: &BootOutcome,
    buf: &mut [u8],
) -> Result<u64, Refusal> {
    let start = layout::slot_start(s.slot);
    let image = buf.get_mut(..s.len as usize).ok_or(Refusal::TooLong {
        max: SLOT_LEN as u32,
    })?;
    flash.read(start, image).map_err(|_| Refusal::Flash)?;
    if let Some(digest) = s.digest {
        let mut hasher = ImageHasher::new();
        for block in image.chunks(READ_BLOCK) {
            hasher.update(block);
        }
        if hasher.finish() != digest {
            return Err(Refusal::Digest);
        }
    }
    let valid = ValidImage::validate(image, &platform.key).map_err(Refusal::Image)?;
    let sequence = valid.sequence();
    if let Boot::Image { sequence: b, .. } = booted.boot
        && sequence <= b
    {
        return Err(Refusal::Stale { booted: b });
    }
    if sequence < booted.counter {
        return Err(Refusal::Revoked {
            counter: booted.counter,
        });
    }
    let commit = Commit {
        len: s.len,
        image_crc: valid.crc(),
        sequence,
    };
    let record = layout::record_sector(s.slot).saturating_add(COMMIT_AT);
    flash
        .write(record, &commit.encode(s.slot))
        .map_err(|_| Refusal::Flash)?;
    Ok(sequence)
}

/// Write the part of `data` (at `offset`) that starts at the next expected offset: whole
/// words, and the image's last partial word padded with the erased value. A chunk
/// beyond the next offset, or already written, changes nothing: the answer names the
/// next offset and the client goes on from there.
fn chunk<F: NorFlash>(
    s: &mut Session,
    offset: u32,
    data: &[u8],
    flash: &mut F,
    platform: &Platform,
) -> Result<(), Refusal> {
    let Some(end) = offset.checked_add(data.len() as u32) else {
        return Ok(());
    };
    let end = end.min(s.len);
    if offset > s.next || end <= s.next {
        return Ok(());
    }
    let skip = s.next.saturating_sub(offset) as usize;
    let keep = end.saturating_sub(offset) as usize;
    let part = data.get(skip..keep).unwrap_or(&[]);
    let w = F::WRITE_SIZE.max(1);
    let whole = part
        .len()
        .saturating_sub(part.len().checked_rem(w).unwrap_or(0));
    let (words, tail) = part.split_at(whole);
    let at = layout::slot_start(s.slot).saturating_add(s.next);
    if !words.is_empty() {
        flash.write(at, words).map_err(|_| Refusal::Flash)?;
    }
    if tail.is_empty() || end != s.len {
        // A partial word before the end waits for the next chunk.
        s.next = s.next.saturating_add(whole as u32);
        return Ok(());
    }
    let mut last = [platform.erased; MAX_WRITE_SIZE];
    for (d, b) in last.iter_mut().zip(tail) {
        *d = *b;
    }
    let word = last.get(..w).unwrap_or(&[]);
    flash
        .write(at.saturating_add(whole as u32), word)
        .map_err(|_| Refusal::Flash)?;
    s.next = end;
    Ok(())
}
