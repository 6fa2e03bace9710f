//! The slots as SMP sees them: their numbering (0 the running slot), image state read
//! and write (test, confirm, permanent), the pending test mark, and image erase. Every
//! flash change updates the slot table these answers read.

use super::*;

impl<F: NorFlash> Firmware<F> {
    /// The running image's version (from its header in `buf`), if an image runs.
    pub(super) fn running_version(&self, buf: &[u8]) -> Option<ImageVersion> {
        self.booted.slot()?;
        ImageHeader::declared_version(buf.get(..self.booted.image_len)?)
    }

    /// The SMP slot number of `slot`: 0 for the running one (A when none runs).
    pub(super) fn smp_slot(&self, slot: Slot) -> u8 {
        let primary = self.booted.slot().unwrap_or(Slot::A);
        u8::from(slot != primary)
    }

    /// The slot of SMP slot number `n` (as [`Firmware::states`] numbers them).
    pub(super) fn slot_numbered(&self, n: u32) -> Option<Slot> {
        let primary = self.booted.slot().unwrap_or(Slot::A);
        match n {
            0 => Some(primary),
            1 => Some(primary.other()),
            _ => None,
        }
    }

    /// Record that `slot` now holds nothing valid (`state`: empty or incomplete).
    pub(super) fn forget(&mut self, slot: Slot, state: SlotState) {
        if let Some(s) = self.booted.slots.get_mut(slot.index()) {
            *s = state;
        }
        if let Some(id) = self.booted.ids.get_mut(slot.index()) {
            *id = None;
        }
    }

    /// Mark the staged image in `slot` for a test boot (pending); the error is the `rc`
    /// and reason to answer.
    pub(super) fn mark_test(&mut self, slot: Slot) -> Result<(), (u16, &'static str)> {
        match boot::mark_test(&mut self.flash, slot, self.platform.erased) {
            Ok(true) => {}
            Ok(false) => return Err((rc::EBADSTATE, "the test flag is damaged")),
            Err(_) => return Err((rc::EUNKNOWN, update::FLASH_ERROR)),
        }
        if let Some(s) = self.booted.slots.get_mut(slot.index())
            && let SlotState::Staged { sequence } = *s
        {
            *s = SlotState::Pending { sequence };
        }
        Ok(())
    }

    /// The image states of both slots, the running (primary) one first, with MCUmgr's
    /// flags: `pending` for an image the next reset boots (`permanent` too when it boots
    /// confirmed, without a test), `confirmed` for the running confirmed image and for the
    /// image a running test reverts to.
    pub fn states(&self) -> ImageStates {
        let mut out = ImageStates::new();
        let primary = self.booted.slot().unwrap_or(Slot::A);
        let running_seq = self.booted.sequence();
        for slot in [primary, primary.other()] {
            let (Some(Some(id)), Some(&state)) = (
                self.booted.ids.get(slot.index()),
                self.booted.slots.get(slot.index()),
            ) else {
                continue;
            };
            let active = self.booted.slot() == Some(slot);
            let boots_next = |sequence: u64| running_seq.is_none_or(|r| sequence > r);
            let (bootable, pending, confirmed, permanent) = match state {
                SlotState::Staged { .. } => (true, false, false, false),
                SlotState::Pending { sequence } => (true, boots_next(sequence), false, false),
                SlotState::Confirmed { sequence } if !active && boots_next(sequence) => {
                    (true, true, false, true)
                }
                SlotState::Confirmed { .. } => (true, false, true, false),
                // The running test image; a reverted one cannot boot again.
                SlotState::Attempted { .. } => (active, false, false, false),
                _ => (false, false, false, false),
            };
            let _ = out.push(ImageState {
                slot: self.smp_slot(slot),
                version: id.version.clone(),
                hash: id.hash,
                bootable,
                pending,
                confirmed,
                active,
                permanent,
            });
        }
        out
    }

    pub(super) fn slot_of(&self, hash: &Digest) -> Option<Slot> {
        Slot::ALL
            .into_iter()
            .find(|s| matches!(self.booted.ids.get(s.index()), Some(Some(id)) if id.hash == *hash))
    }

    pub(super) fn state_write<'r>(&mut self, hash: Option<Digest>, confirm: bool) -> Response<'r> {
        self.just_uploaded = None;
        let running = self.booted.slot();
        let slot = match hash {
            Some(h) => match self.slot_of(&h) {
                Some(s) => Some(s),
                None => return Response::error(rc::ENOENT, "no image with this hash"),
            },
            None if confirm => running,
            None => return Response::error(rc::EINVAL, "a test needs the image's hash"),
        };
        let Some(slot) = slot else {
            return Response::error(rc::EBADSTATE, "no image runs (the fallback drives)");
        };
        if Some(slot) == running {
            if confirm && self.confirm().is_err() {
                return Response::error(rc::EUNKNOWN, Refusal::Flash);
            }
            return Response::States(self.states());
        }
        let state = self.booted.slots.get(slot.index()).copied();
        let newer = state
            .and_then(SlotState::sequence)
            .is_some_and(|q| self.booted.sequence().is_none_or(|r| q > r));
        match state {
            Some(SlotState::Staged { .. } | SlotState::Pending { .. }) if !newer => {
                Response::error(
                    rc::EBADSTATE,
                    "the firmware boots the highest sequence number: this image is older",
                )
            }
            Some(SlotState::Staged { .. } | SlotState::Pending { .. }) if confirm => {
                // Permanent: the next boot runs it confirmed, without a test.
                match boot::confirm(&mut self.flash, slot, self.platform.erased) {
                    Ok(true) => {}
                    Ok(false) => {
                        return Response::error(rc::EBADSTATE, "the confirm flag is damaged");
                    }
                    Err(_) => return Response::error(rc::EUNKNOWN, Refusal::Flash),
                }
                if let Some(s) = self.booted.slots.get_mut(slot.index())
                    && let Some(sequence) = s.sequence()
                {
                    *s = SlotState::Confirmed { sequence };
                }
                Response::States(self.states())
            }
            Some(SlotState::Staged { .. } | SlotState::Pending { .. }) => {
                match self.mark_test(slot) {
                    Ok(()) => Response::States(self.states()),
                    Err((code, reason)) => Response::error(code, reason),
                }
            }
            // Marked permanent already: a test or a confirm changes nothing.
            Some(SlotState::Confirmed { .. }) if newer => Response::States(self.states()),
            Some(SlotState::Attempted { .. }) => Response::error(
                rc::EBADSTATE,
                "this image failed its test and was reverted: upload it again",
            ),
            Some(SlotState::Revoked { counter, .. }) => Response::error(
                rc::EBADSTATE,
                format_args!("this image is below the security counter ({counter})"),
            ),
            _ => Response::error(
                rc::EBADSTATE,
                "the firmware boots the highest sequence number: this image is older",
            ),
        }
    }

    pub(super) fn erase<'r, C: Clock>(
        &mut self,
        slot: Option<u32>,
        client: ClientId,
        now: u64,
        buf: &mut [u8],
        clock: &mut C,
    ) -> Response<'r> {
        let target = match slot.map(|n| self.slot_numbered(n)) {
            None => target_slot(&self.booted.boot, &self.booted.slots),
            Some(Some(s)) => s,
            Some(None) => {
                return Response::error(rc::EINVAL, "no such slot: slots are 0 and 1");
            }
        };
        if Some(target) == self.booted.slot() {
            return Response::error(rc::EBADSTATE, "slot 0 runs: only slot 1 can be erased");
        }
        if !self.updater.free_for(client, now) {
            return Response::error(rc::EBUSY, Refusal::Busy);
        }
        // The other slot holds what a failed test reverts to: settle the test first.
        if self.test_and_confirm(buf, clock).is_err() {
            return Response::error(rc::EUNKNOWN, Refusal::Flash);
        }
        if Some(target) == self.booted.slot() {
            // The failed test reverted to the image in `target`.
            return Response::error(rc::EBADSTATE, "the running slot cannot be erased");
        }
        self.updater.clear();
        self.just_uploaded = None;
        if let Err(r) = update::erase_used(&mut self.flash, target, self.platform.erased) {
            self.forget(target, SlotState::Incomplete);
            return Response::error(rc::EUNKNOWN, r);
        }
        self.forget(target, SlotState::Empty);
        Response::Done
    }
}
