//! The receiving side of the flashing protocol ([`hwirl_core::wire`]): a state machine that
//! turns commands into flash operations and replies.
//!
//! ```text
//!            Hello ok             Begin (erase record, erase sectors)
//! [no hello] --------> [ready] ----------------------------------> [receiving len, digest, next]
//!                         ^                                           |  Chunk at next: write, next += n
//!                         |   Finish: digest, validate, seq, commit   |  Chunk below next: ack (idempotent)
//!                         +-------------------------------------------+  Begin, same digest: ack next (resume)
//! ```
//!
//! An update goes into the slot that is not running. [`Command::Begin`] first erases that
//! slot's record sector (so a half-written slot can never look committed), then the
//! sectors the image needs. [`Command::Finish`] reads the slot back and checks the SHA-256
//! digest announced in Begin, validates the image in full against the firmware's key, and
//! refuses an image whose sequence number is not above the running one; only then does it
//! write the commit record, as the last write of the update.
//!
//! The session lives in RAM: it survives a broken link (the host reconnects and resumes
//! with the same Begin), not a reset (the next Begin starts over, erasing again).

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::image::ValidImage;
use hwirl_core::wire::{
    Boot, Command, Digest, ImageHasher, NakReason, PROTOCOL_VERSION, Refusal, Reply, SCHEMA_HASH,
    Slot,
};

use crate::boot::Platform;
use crate::layout::{self, COMMIT_AT, Commit, ERASE_SIZE, MAX_WRITE_SIZE, SLOT_LEN};

/// An update being received.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Session {
    /// The slot being written.
    pub slot: Slot,
    /// The image length.
    pub len: u32,
    /// The announced SHA-256.
    pub digest: Digest,
    /// The next offset expected.
    pub next: u32,
}

/// What handling a command led to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Step {
    /// Answer with this reply.
    Reply(Reply),
    /// The image in `slot` is committed: reboot into it, self-test it, then answer.
    Committed {
        /// The slot written.
        slot: Slot,
    },
    /// Answer with the firmware's info (Hello accepted, or Status).
    Info,
}

/// The protocol state machine (see the module docs).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Updater {
    hello: bool,
    session: Option<Session>,
    committed: bool,
}

/// Bytes read from flash at a time while hashing.
const READ_BLOCK: usize = 256;

impl Updater {
    /// No hello yet, no session.
    pub const fn new() -> Updater {
        Updater {
            hello: false,
            session: None,
            committed: false,
        }
    }

    /// A new link (a reconnect): a new hello is needed; the session is kept for resuming.
    pub fn link_reset(&mut self) {
        self.hello = false;
    }

    /// The update being received, if any.
    pub const fn session(&self) -> Option<&Session> {
        self.session.as_ref()
    }

    /// Whether the hello exchange succeeded on this link.
    pub const fn has_hello(&self) -> bool {
        self.hello
    }

    /// The same link state (hello) without an update in progress, e.g. after the running
    /// image changed under the session.
    pub const fn without_session(self) -> Updater {
        Updater {
            hello: self.hello,
            session: None,
            committed: false,
        }
    }

    /// Handle one command. `running` is what the firmware booted; `buf` is the image
    /// buffer (its length bounds the image length), used by Finish to validate.
    pub fn handle<F: NorFlash>(
        &mut self,
        command: &Command,
        flash: &mut F,
        platform: &Platform,
        running: &Boot,
        buf: &mut [u8],
    ) -> Step {
        const { assert!(F::WRITE_SIZE <= MAX_WRITE_SIZE) };
        let refuse = |r| Step::Reply(Reply::Refused(r));
        match command {
            Command::Hello { version, schema } => {
                if *version != PROTOCOL_VERSION {
                    return refuse(Refusal::Version {
                        firmware: PROTOCOL_VERSION,
                    });
                }
                if *schema != SCHEMA_HASH {
                    return refuse(Refusal::Schema {
                        firmware: SCHEMA_HASH,
                    });
                }
                self.hello = true;
                Step::Info
            }
            _ if !self.hello => refuse(Refusal::NoHello),
            Command::Status => Step::Info,
            Command::Begin { len, digest } => self.begin(*len, *digest, flash, running, buf),
            Command::Chunk { offset, data } => {
                let Some(s) = self.session.as_mut() else {
                    return refuse(Refusal::NoSession);
                };
                let step = chunk(s, *offset, data, flash, platform);
                if step == Step::Reply(Reply::Refused(Refusal::Flash)) {
                    // A failed write may have left words half-written: start over.
                    self.session = None;
                }
                step
            }
            Command::Finish => self.finish(flash, platform, running, buf),
        }
    }

    fn begin<F: NorFlash>(
        &mut self,
        len: u32,
        digest: Digest,
        flash: &mut F,
        running: &Boot,
        buf: &[u8],
    ) -> Step {
        let max = SLOT_LEN.min(buf.len());
        if len as usize > max {
            return Step::Reply(Reply::Refused(Refusal::TooLong { max: max as u32 }));
        }
        if let Some(s) = &self.session
            && s.digest == digest
            && s.len == len
        {
            return Step::Reply(Reply::Ack { next: s.next });
        }
        self.session = None;
        self.committed = false;
        let slot = match running {
            Boot::Image { slot, .. } => slot.other(),
            Boot::Fallback => Slot::A,
        };
        let record = layout::record_sector(slot);
        let start = layout::slot_start(slot);
        let sectors = (len as usize).div_ceil(ERASE_SIZE);
        let end = start.saturating_add(sectors.saturating_mul(ERASE_SIZE) as u32);
        let erased = flash
            .erase(record, record.saturating_add(ERASE_SIZE as u32))
            .and_then(|()| flash.erase(start, end));
        if erased.is_err() {
            return Step::Reply(Reply::Refused(Refusal::Flash));
        }
        self.session = Some(Session {
            slot,
            len,
            digest,
            next: 0,
        });
        Step::Reply(Reply::Ack { next: 0 })
    }

    fn finish<F: NorFlash>(
        &mut self,
        flash: &mut F,
        platform: &Platform,
        running: &Boot,
        buf: &mut [u8],
    ) -> Step {
        let refuse = |r| Step::Reply(Reply::Refused(r));
        let Some(s) = self.session else {
            // A retransmitted Finish after a commit: answer what runs.
            return if self.committed {
                Step::Reply(Reply::Booted(running.clone()))
            } else {
                refuse(Refusal::NoSession)
            };
        };
        if s.next != s.len {
            return Step::Reply(Reply::Nak {
                reason: NakReason::OutOfOrder,
                next: s.next,
            });
        }
        // Any failure below ends the session: the next Begin erases and starts over.
        self.session = None;
        let start = layout::slot_start(s.slot);
        let len = s.len as usize;
        let Some(image) = buf.get_mut(..len) else {
            return refuse(Refusal::TooLong {
                max: buf.len() as u32,
            });
        };
        if flash.read(start, image).is_err() {
            return refuse(Refusal::Flash);
        }
        let mut hasher = ImageHasher::new();
        for block in image.chunks(READ_BLOCK) {
            hasher.update(block);
        }
        if hasher.finish() != s.digest {
            return refuse(Refusal::Digest);
        }
        let valid = match ValidImage::validate(image, &platform.key) {
            Ok(v) => v,
            Err(e) => return refuse(Refusal::Image(e)),
        };
        if let Boot::Image { sequence, .. } = running
            && valid.sequence() <= *sequence
        {
            return refuse(Refusal::Stale { booted: *sequence });
        }
        let commit = Commit {
            len: s.len,
            image_crc: valid.crc(),
            sequence: valid.sequence(),
        };
        let record = layout::record_sector(s.slot).saturating_add(COMMIT_AT);
        if flash.write(record, &commit.encode(s.slot)).is_err() {
            return refuse(Refusal::Flash);
        }
        self.committed = true;
        Step::Committed { slot: s.slot }
    }
}

fn chunk<F: NorFlash>(
    s: &mut Session,
    offset: u32,
    data: &[u8],
    flash: &mut F,
    platform: &Platform,
) -> Step {
    let nak = |reason, next| Step::Reply(Reply::Nak { reason, next });
    let Some(end) = offset.checked_add(data.len() as u32) else {
        return nak(NakReason::OutOfOrder, s.next);
    };
    if end > s.len || offset > s.next {
        return nak(NakReason::OutOfOrder, s.next);
    }
    if end <= s.next {
        // Already written: chunks are idempotent.
        return Step::Reply(Reply::Ack { next: s.next });
    }
    let skip = s.next.saturating_sub(offset) as usize;
    let part = data.get(skip..).unwrap_or(&[]);
    let w = F::WRITE_SIZE.max(1);
    let whole = part
        .len()
        .saturating_sub(part.len().checked_rem(w).unwrap_or(0));
    let (words, tail) = part.split_at(whole);
    if !tail.is_empty() && end != s.len {
        return nak(NakReason::Misaligned, s.next);
    }
    let at = layout::slot_start(s.slot).saturating_add(s.next);
    let mut ok = words.is_empty() || flash.write(at, words).is_ok();
    if ok && !tail.is_empty() {
        // The image's last partial word, padded with the erased value.
        let mut last = [platform.erased; MAX_WRITE_SIZE];
        for (d, b) in last.iter_mut().zip(tail) {
            *d = *b;
        }
        let word = last.get(..w).unwrap_or(&[]);
        ok = flash.write(at.saturating_add(whole as u32), word).is_ok();
    }
    if !ok {
        return Step::Reply(Reply::Refused(Refusal::Flash));
    }
    s.next = end;
    Step::Reply(Reply::Ack { next: s.next })
}
