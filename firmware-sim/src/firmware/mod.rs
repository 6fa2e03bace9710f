//! The firmware: boot, the SMP management endpoint, and the control loop's start, over
//! any [`NorFlash`].
//!
//! [`Firmware::handle`] answers one SMP packet, whatever carried it (a UDP datagram, a
//! serial frame through [`SerialEndpoint`]):
//!
//! | command | what the firmware does |
//! | --- | --- |
//! | OS echo, MCUmgr parameters | answers |
//! | OS reset | answers, then [`Firmware::reset`]: reboot; a pending image boots in its test state, runs its self-test and is confirmed, or reverted when it fails |
//! | image state read | both slots' images: hash, version, bootable, pending, confirmed, active |
//! | image state write | `confirm` without a hash (or with the running one's) confirms the running image; `confirm` with the other slot's hash makes its pending image permanent; a test of a pending image is already set |
//! | image upload | see [`crate::update`]; the last chunk commits the image as pending |
//! | image erase | erases the slot that is not running (unless another client uploads to it) |
//!
//! The image buffer is the caller's (a `static` on a vehicle; [`MAX_IMAGE_LEN`] bytes holds
//! any image), passed to each call that needs it, so that the control loop can borrow the
//! booted image from it while the firmware state stays separately owned.
//!
//! [`MAX_IMAGE_LEN`]: hwirl_core::image::MAX_IMAGE_LEN

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::highway::TrafficModel;
use hwirl_core::image::ValidImage;
use hwirl_core::wire::smp::{
    BUF_COUNT, BUF_SIZE, Header, ImageState, ImageStates, Request, Response, SmpError, VERSION_LEN,
    rc,
};
use hwirl_core::wire::{Boot, Digest, Slot, SlotState};

use crate::boot::{self, BootOutcome, Platform, read_commit};
use crate::control::{Controller, Pilot, SELF_TEST_SEED, SELF_TEST_STEPS, self_test};
use crate::layout::{self, CommitField};
use crate::serial::Clock;
use crate::update::{self, ClientId, Refusal, Session, Step, Updater, target_slot};

/// The firmware's name and version.
pub const FIRMWARE_NAME: &str = concat!("hwirl-fw ", env!("CARGO_PKG_VERSION"));

/// What SMP calls an image's identity: its hash and version.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImageId {
    /// The image hash (`image state-read`'s `hash`, what `state-write` names).
    pub hash: Digest,
    /// The version, `major.minor.revision.build`.
    pub version: heapless::String<VERSION_LEN>,
}

/// The one place that says what an image's SMP hash and version are: MCUboot's image
/// hash (the SHA256 TLV) and the header's version as Zephyr's image manager prints it
/// (`major.minor.revision`, then `.build` when the build number is not 0).
pub fn image_id(image: &ValidImage<'_>) -> ImageId {
    let mut version = heapless::String::new();
    let v = image.version();
    let _ = core::fmt::write(
        &mut Truncate(&mut version),
        format_args!("{}.{}.{}", v.major, v.minor, v.revision),
    );
    if v.build != 0 {
        let _ = core::fmt::write(&mut Truncate(&mut version), format_args!(".{}", v.build));
    }
    ImageId {
        hash: *image.hash(),
        version,
    }
}

/// A `fmt::Write` into a `heapless::String` that keeps what fits.
struct Truncate<'a, const N: usize>(&'a mut heapless::String<N>);

impl<const N: usize> core::fmt::Write for Truncate<'_, N> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for c in s.chars() {
            if self.0.push(c).is_err() {
                break;
            }
        }
        Ok(())
    }
}

/// What answering a packet led to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Answered {
    /// Bytes of the answer in the output buffer (0: no answer, the packet had no
    /// readable header).
    pub len: usize,
    /// A reset was asked for: send the answer, then call [`Firmware::reset`].
    pub reset: bool,
}

/// The firmware state: flash, platform, what booted, the identities of both slots'
/// images and the upload state machine. Fixed size, no heap.
#[derive(Debug)]
pub struct Firmware<F> {
    flash: F,
    platform: Platform,
    booted: BootOutcome,
    ids: [Option<ImageId>; 2],
    updater: Updater,
}

impl<F: NorFlash> Firmware<F> {
    /// The firmware before its first boot (it reports the fallback until
    /// [`Firmware::reboot`]). Keeps the flash even when that boot fails.
    pub const fn new(flash: F, platform: Platform) -> Self {
        Firmware {
            flash,
            platform,
            booted: BootOutcome {
                boot: Boot::Fallback,
                slots: [SlotState::Empty; 2],
                image_len: 0,
            },
            ids: [None, None],
            updater: Updater::new(),
        }
    }

    /// Power on: boot from `flash` (see [`boot::boot`]), leaving the booted image in `buf`.
    ///
    /// # Errors
    /// A flash error during boot.
    pub fn start(flash: F, platform: Platform, buf: &mut [u8]) -> Result<Self, F::Error> {
        let mut fw = Firmware::new(flash, platform);
        fw.reboot(buf)?;
        Ok(fw)
    }

    /// Boot again (a reset without losing power): an upload in progress is dropped.
    ///
    /// # Errors
    /// A flash error during boot.
    pub fn reboot(&mut self, buf: &mut [u8]) -> Result<(), F::Error> {
        self.updater = Updater::new();
        self.booted = boot::boot(&mut self.flash, &self.platform, buf)?;
        // The other slot's identity: read it into the buffer, then the booted image back.
        let booted = self.booted.slot();
        self.ids = [None, None];
        for slot in Slot::ALL {
            if Some(slot) != booted {
                let id = self.scan_id(slot, buf)?;
                if let Some(dst) = self.ids.get_mut(slot.index()) {
                    *dst = id;
                }
            }
        }
        self.reload(buf)?;
        if let Some(slot) = booted {
            let id = buf
                .get(..self.booted.image_len)
                .and_then(|b| ValidImage::validate(b, &self.platform.key).ok())
                .map(|v| image_id(&v));
            if let Some(dst) = self.ids.get_mut(slot.index()) {
                *dst = id;
            }
        }
        Ok(())
    }

    /// The identity of the valid image in `slot`, read through `buf`.
    fn scan_id(&mut self, slot: Slot, buf: &mut [u8]) -> Result<Option<ImageId>, F::Error> {
        let state = self.booted.slots.get(slot.index()).copied();
        if state.and_then(SlotState::sequence).is_none() {
            return Ok(None);
        }
        let CommitField::Valid(c) = read_commit(&mut self.flash, slot, self.platform.erased)?
        else {
            return Ok(None);
        };
        let Some(image) = buf.get_mut(..c.len as usize) else {
            return Ok(None);
        };
        self.flash.read(layout::slot_start(slot), image)?;
        Ok(ValidImage::validate(image, &self.platform.key)
            .ok()
            .map(|v| image_id(&v)))
    }

    /// What booted.
    pub const fn booted(&self) -> &BootOutcome {
        &self.booted
    }

    /// The identities of the images in slots A and B (`None`: no valid image).
    pub const fn image_ids(&self) -> &[Option<ImageId>; 2] {
        &self.ids
    }

    /// The upload being received, if any.
    pub const fn session(&self) -> Option<&Session> {
        self.updater.session()
    }

    /// The platform (key, erased value).
    pub const fn platform(&self) -> &Platform {
        &self.platform
    }

    /// The flash.
    pub const fn flash(&self) -> &F {
        &self.flash
    }

    /// The flash, mutably (for the harness: power cuts, statistics).
    pub fn flash_mut(&mut self) -> &mut F {
        &mut self.flash
    }

    /// Give the flash back (a power-off).
    pub fn into_flash(self) -> F {
        self.flash
    }

    /// The pilot for the booted image in `buf` (the fallback if none booted). The image is
    /// validated once more, as it is borrowed for the drive.
    pub fn pilot<'b>(&self, buf: &'b [u8]) -> Pilot<'b> {
        if self.booted.boot == Boot::Fallback {
            return Pilot::Fallback;
        }
        match buf
            .get(..self.booted.image_len)
            .map(|b| ValidImage::validate(b, &self.platform.key))
        {
            Some(Ok(image)) => Pilot::Image(image),
            _ => Pilot::Fallback,
        }
    }

    /// Confirm the running test image (after its self-test passed).
    ///
    /// # Errors
    /// A flash error.
    pub fn confirm(&mut self) -> Result<bool, F::Error> {
        let Boot::Image {
            slot,
            sequence,
            confirmed,
            ..
        } = &mut self.booted.boot
        else {
            return Ok(false);
        };
        if *confirmed {
            return Ok(true);
        }
        let ok = boot::confirm(&mut self.flash, *slot, self.platform.erased)?;
        if ok {
            *confirmed = true;
            if let Some(s) = self.booted.slots.get_mut(slot.index()) {
                *s = SlotState::Confirmed {
                    sequence: *sequence,
                };
            }
        }
        Ok(ok)
    }

    /// Whether the running image is in its test state (booted, not yet confirmed).
    fn testing(&self) -> bool {
        matches!(
            self.booted.boot,
            Boot::Image {
                confirmed: false,
                ..
            }
        )
    }

    /// Read the running image back into `buf`.
    fn reload(&mut self, buf: &mut [u8]) -> Result<(), F::Error> {
        let (Some(slot), Some(image)) = (self.booted.slot(), buf.get_mut(..self.booted.image_len))
        else {
            return Ok(());
        };
        self.flash.read(layout::slot_start(slot), image)
    }

    /// If the booted image runs in its test state: drive its self-test (on its own
    /// traffic, [`SELF_TEST_SEED`]) and confirm it when it passes, or reboot (which
    /// reverts it) when it fails. Returns whether a tested image passed (true when there
    /// was nothing to test).
    ///
    /// # Errors
    /// A flash error while confirming or rebooting.
    pub fn test_and_confirm<C: Clock>(
        &mut self,
        buf: &mut [u8],
        clock: &mut C,
    ) -> Result<bool, F::Error> {
        if !self.testing() {
            return Ok(true);
        }
        let mut c = Controller::new(self.pilot(buf), TrafficModel::DEFAULT, SELF_TEST_SEED);
        if self_test(&mut c, clock, SELF_TEST_STEPS).is_err() {
            // The attempt flag is set: this boot reverts to the other slot.
            self.reboot(buf)?;
            return Ok(false);
        }
        self.confirm()
    }

    /// The reset an SMP `os reset` asks for (after its answer went out): reboot; a
    /// pending image boots in its test state, runs its self-test and is confirmed, or
    /// reverted when the self-test fails.
    ///
    /// # Errors
    /// A flash error.
    pub fn reset<C: Clock>(&mut self, buf: &mut [u8], clock: &mut C) -> Result<(), F::Error> {
        self.reboot(buf)?;
        self.test_and_confirm(buf, clock)?;
        Ok(())
    }

    /// Answer one SMP packet from `client` into `out` (at least [`BUF_SIZE`] bytes).
    pub fn handle<C: Clock>(
        &mut self,
        packet: &[u8],
        client: ClientId,
        out: &mut [u8],
        buf: &mut [u8],
        clock: &mut C,
    ) -> Answered {
        let none = Answered {
            len: 0,
            reset: false,
        };
        let Ok(header) = Header::decode(packet) else {
            return none;
        };
        let (response, reset) = match Request::decode(packet) {
            Ok((_, request)) => {
                let reset = request == Request::Reset;
                (self.respond(&request, client, buf, clock), reset)
            }
            Err(e) => (Response::error(e.rc(), e), false),
        };
        let len = match response.encode(&header, out) {
            Ok(n) => n,
            Err(_) => Response::error(rc::ENOMEM, SmpError::TooLong)
                .encode(&header, out)
                .unwrap_or(0),
        };
        Answered { len, reset }
    }

    fn respond<'r, C: Clock>(
        &mut self,
        request: &Request<'r>,
        client: ClientId,
        buf: &mut [u8],
        clock: &mut C,
    ) -> Response<'r> {
        let now = clock.now_us();
        match request {
            Request::Echo { d } => Response::Echo { r: d },
            Request::Reset => Response::Done,
            Request::Params => Response::Params {
                buf_size: BUF_SIZE as u32,
                buf_count: BUF_COUNT,
            },
            Request::StateRead => Response::States(self.states()),
            Request::StateWrite { hash, confirm } => self.state_write(*hash, *confirm),
            Request::Erase { slot } => self.erase(*slot, client, now, buf, clock),
            Request::Upload(u) => {
                if u.image != 0 {
                    return Response::error(rc::EINVAL, "hwirl has one image (image 0)");
                }
                if u.off == 0 && self.testing() && self.updater.free_for(client, now) {
                    // The upload erases the other slot, which holds the image a failed
                    // test reverts to: settle the test first.
                    if self.test_and_confirm(buf, clock).is_err() {
                        return Response::error(rc::EUNKNOWN, Refusal::Flash);
                    }
                }
                let step = self.updater.upload(
                    u,
                    client,
                    now,
                    &mut self.flash,
                    &self.platform,
                    &self.booted.boot,
                    &self.booted.slots,
                    buf,
                );
                self.upload_answer(step, buf)
            }
        }
    }

    fn upload_answer<'r>(&mut self, step: Step, buf: &mut [u8]) -> Response<'r> {
        let answer = match step {
            Step::Next(off) => {
                return Response::Upload { off, matched: None };
            }
            Step::Committed {
                slot,
                len,
                sequence,
                matched,
            } => {
                let id = buf
                    .get(..len as usize)
                    .and_then(|b| ValidImage::validate(b, &self.platform.key).ok())
                    .map(|v| image_id(&v));
                if let Some(dst) = self.ids.get_mut(slot.index()) {
                    *dst = id;
                }
                if let Some(s) = self.booted.slots.get_mut(slot.index()) {
                    *s = SlotState::Pending { sequence };
                }
                Response::Upload {
                    off: len,
                    matched: matched.then_some(true),
                }
            }
            Step::Refused(r) => {
                let code = match r {
                    Refusal::Busy => rc::EBUSY,
                    Refusal::Digest => rc::ECORRUPT,
                    Refusal::Image(_) | Refusal::Stale { .. } => rc::EACCESSDENIED,
                    Refusal::TooLong { .. } | Refusal::NoSession => rc::EINVAL,
                    Refusal::Flash => rc::EUNKNOWN,
                };
                Response::error(code, r)
            }
        };
        // The last chunk read the received image into `buf`, over the running one: put
        // the running image back, so the control loop keeps driving with it.
        if !matches!(step, Step::Refused(Refusal::Busy)) && self.reload(buf).is_err() {
            return Response::error(rc::EUNKNOWN, Refusal::Flash);
        }
        answer
    }

    /// The SMP slot number of `slot`: 0 for the running one (A when none runs).
    fn smp_slot(&self, slot: Slot) -> u8 {
        let primary = self.booted.slot().unwrap_or(Slot::A);
        u8::from(slot != primary)
    }

    /// The image states of both slots, the running (primary) one first.
    pub fn states(&self) -> ImageStates {
        let mut out = ImageStates::new();
        let primary = self.booted.slot().unwrap_or(Slot::A);
        for slot in [primary, primary.other()] {
            let (Some(Some(id)), Some(state)) = (
                self.ids.get(slot.index()),
                self.booted.slots.get(slot.index()),
            ) else {
                continue;
            };
            let active = self.booted.slot() == Some(slot);
            let pending = matches!(state, SlotState::Pending { .. });
            let confirmed = matches!(state, SlotState::Confirmed { .. });
            let _ = out.push(ImageState {
                slot: self.smp_slot(slot),
                version: id.version.clone(),
                hash: id.hash,
                bootable: !matches!(state, SlotState::Attempted { .. }),
                pending,
                confirmed,
                active,
                permanent: false,
            });
        }
        out
    }

    fn slot_of(&self, hash: &Digest) -> Option<Slot> {
        Slot::ALL
            .into_iter()
            .find(|s| matches!(self.ids.get(s.index()), Some(Some(id)) if id.hash == *hash))
    }

    fn state_write<'r>(&mut self, hash: Option<Digest>, confirm: bool) -> Response<'r> {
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
        let state = self.booted.slots.get(slot.index()).copied();
        if Some(slot) == running {
            if confirm && self.confirm().is_err() {
                return Response::error(rc::EUNKNOWN, Refusal::Flash);
            }
            return Response::States(self.states());
        }
        match state {
            Some(SlotState::Pending { .. }) if confirm => {
                match boot::confirm(&mut self.flash, slot, self.platform.erased) {
                    Ok(true) => {}
                    Ok(false) => {
                        return Response::error(rc::EBADSTATE, "the confirm flag is damaged");
                    }
                    Err(_) => return Response::error(rc::EUNKNOWN, Refusal::Flash),
                }
                let mut states = self.states();
                for s in states.iter_mut() {
                    if s.slot == self.smp_slot(slot) {
                        s.permanent = true;
                    }
                }
                Response::States(states)
            }
            // Committed images are pending already: the next reset tests them.
            Some(SlotState::Pending { .. }) => Response::States(self.states()),
            Some(SlotState::Attempted { .. }) => Response::error(
                rc::EBADSTATE,
                "this image failed its test and was reverted: upload it again",
            ),
            _ => Response::error(
                rc::EBADSTATE,
                "the firmware boots the highest sequence number: this image is older",
            ),
        }
    }

    fn erase<'r, C: Clock>(
        &mut self,
        slot: Option<u32>,
        client: ClientId,
        now: u64,
        buf: &mut [u8],
        clock: &mut C,
    ) -> Response<'r> {
        if slot == Some(0) {
            return Response::error(rc::EBADSTATE, "slot 0 runs: only slot 1 can be erased");
        }
        if !self.updater.free_for(client, now) {
            return Response::error(rc::EBUSY, Refusal::Busy);
        }
        // The other slot holds what a failed test reverts to: settle the test first.
        if self.test_and_confirm(buf, clock).is_err() {
            return Response::error(rc::EUNKNOWN, Refusal::Flash);
        }
        let target = target_slot(&self.booted.boot, &self.booted.slots);
        if Some(target) == self.booted.slot() {
            return Response::error(rc::EBADSTATE, "the running slot cannot be erased");
        }
        self.updater.clear();
        if let Err(r) = update::erase_used(&mut self.flash, target, self.platform.erased) {
            return Response::error(rc::EUNKNOWN, r);
        }
        if let Some(s) = self.booted.slots.get_mut(target.index()) {
            *s = SlotState::Empty;
        }
        if let Some(id) = self.ids.get_mut(target.index()) {
            *id = None;
        }
        Response::Done
    }
}

mod serial_endpoint;
pub use serial_endpoint::{SERIAL_CLIENT, SerialEndpoint};
