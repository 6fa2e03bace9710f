//! The firmware: boot, the flashing endpoint on a serial link, and the control loop's
//! start, over any [`NorFlash`].
//!
//! The image buffer is the caller's (a `static` on a vehicle; [`MAX_IMAGE_LEN`] bytes holds
//! any image), passed to each call that needs it, so that the control loop can borrow the
//! booted image from it while the firmware state stays separately owned.
//!
//! [`MAX_IMAGE_LEN`]: hwirl_core::image::MAX_IMAGE_LEN

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::highway::TrafficModel;
use hwirl_core::image::ValidImage;
use hwirl_core::wire::{
    Boot, Command, FIRMWARE_NAME_LEN, FrameDecoder, Info, MAX_FRAME_LEN, NakReason,
    PROTOCOL_VERSION, Refusal, Reply, Request, Response, SCHEMA_HASH, SlotState, UNKNOWN_ID,
    encode_frame, key_id,
};

use crate::boot::{self, BootOutcome, Platform};
use crate::control::{Controller, Pilot, SELF_TEST_SEED, SELF_TEST_STEPS, self_test};
use crate::layout::{self, SLOT_LEN};
use crate::serial::{Clock, Serial, SerialError};
use crate::update::{Session, Step, Updater};

/// The firmware's name and version, as reported in [`Info`].
pub const FIRMWARE_NAME: &str = concat!("hwirl-fw ", env!("CARGO_PKG_VERSION"));

const _: () = assert!(FIRMWARE_NAME.len() <= FIRMWARE_NAME_LEN);

/// The firmware state: flash, platform, what booted, the protocol state machine and the
/// frame decoder. Fixed size, no heap.
#[derive(Debug)]
pub struct Firmware<F> {
    flash: F,
    platform: Platform,
    booted: BootOutcome,
    updater: Updater,
    decoder: FrameDecoder,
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
            updater: Updater::new(),
            decoder: FrameDecoder::new(),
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

    /// Boot again (a reset without losing power): the protocol session is dropped.
    ///
    /// # Errors
    /// A flash error during boot.
    pub fn reboot(&mut self, buf: &mut [u8]) -> Result<(), F::Error> {
        self.booted = boot::boot(&mut self.flash, &self.platform, buf)?;
        self.updater = Updater::new();
        self.decoder.reset();
        Ok(())
    }

    /// What booted.
    pub const fn booted(&self) -> &BootOutcome {
        &self.booted
    }

    /// The update being received, if any (what the protocol state machine expects next).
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

    /// What the firmware reports in the hello exchange.
    pub fn info(&self) -> Info {
        let mut firmware = heapless::String::new();
        // FIRMWARE_NAME fits (checked at compile time).
        let _ = firmware.push_str(FIRMWARE_NAME);
        Info {
            version: PROTOCOL_VERSION,
            schema: SCHEMA_HASH,
            firmware,
            key_id: key_id(&self.platform.key),
            write_size: F::WRITE_SIZE as u32,
            slot_capacity: SLOT_LEN as u32,
            slots: self.booted.slots,
            boot: self.booted.boot.clone(),
        }
    }

    /// Answer one request. A committed update reboots into the new image, runs its
    /// self-test on `clock` and confirms it before the answer ([`Reply::Booted`]).
    ///
    /// An update that begins while the running image is still in its test state settles
    /// the test first (self-test, then confirm or revert): the update erases the other
    /// slot, which holds the image a failed test reverts to, so it must not be erased
    /// while that image may still be needed.
    pub fn handle<C: Clock>(
        &mut self,
        request: &Request,
        buf: &mut [u8],
        clock: &mut C,
    ) -> Response {
        let reply = self.reply(&request.command, buf, clock);
        Response {
            id: request.id,
            reply,
        }
    }

    fn reply<C: Clock>(&mut self, command: &Command, buf: &mut [u8], clock: &mut C) -> Reply {
        if matches!(command, Command::Begin { .. }) && self.updater.has_hello() && self.testing() {
            let hello = self.updater.clone();
            match self.test_and_confirm(buf, clock) {
                Ok(true) => {}
                // Reverted (a reboot): keep the hello; no session can exist in a test boot.
                Ok(false) => self.updater = hello.without_session(),
                Err(_) => return Reply::Refused(Refusal::Flash),
            }
        }
        let step = self.updater.handle(
            command,
            &mut self.flash,
            &self.platform,
            &self.booted.boot,
            buf,
        );
        match step {
            Step::Reply(r) if matches!(command, Command::Finish) => {
                // Finish read the received image into `buf`, over the running one: put
                // the running image back, so the control loop keeps driving with it.
                match self.reload(buf) {
                    Ok(()) => r,
                    Err(_) => Reply::Refused(Refusal::Flash),
                }
            }
            Step::Reply(r) => r,
            Step::Info => Reply::Info(self.info()),
            Step::Committed { .. } => self.boot_new(buf, clock),
        }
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

    /// Reboot into a committed image, self-test it and confirm it.
    fn boot_new<C: Clock>(&mut self, buf: &mut [u8], clock: &mut C) -> Reply {
        // Keep the protocol state (hello, the committed flag) across the simulated reset,
        // so a retransmitted Finish is answered.
        let updater = self.updater.clone();
        if self.reboot(buf).is_err() {
            return Reply::Refused(Refusal::Flash);
        }
        self.updater = updater;
        match self.test_and_confirm(buf, clock) {
            Ok(true) => Reply::Booted(self.booted.boot.clone()),
            Ok(false) => {
                self.updater = Updater::new();
                Reply::Refused(Refusal::SelfTest)
            }
            Err(_) => Reply::Refused(Refusal::Flash),
        }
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

    /// A new serial connection: forget a partial frame, expect a new hello. An update in
    /// progress is kept, so the host can resume it.
    pub fn link_reset(&mut self) {
        self.updater.link_reset();
        self.decoder.reset();
    }

    /// Serve the flashing protocol: read what arrived on `serial`, answer every complete
    /// frame (an undecodable one with a NAK). Returns when no more bytes are waiting.
    ///
    /// # Errors
    /// The serial link failed or closed.
    pub fn poll<S: Serial, C: Clock>(
        &mut self,
        serial: &mut S,
        buf: &mut [u8],
        clock: &mut C,
    ) -> Result<usize, SerialError> {
        let mut input = [0u8; 256];
        let n = serial.read(&mut input)?;
        for &byte in input.get(..n).unwrap_or(&[]) {
            let response = match self.decoder.push::<Request>(byte) {
                None => continue,
                Some(Ok(request)) => self.handle(&request, buf, clock),
                Some(Err(_)) => Response {
                    id: UNKNOWN_ID,
                    reply: Reply::Nak {
                        reason: NakReason::BadFrame,
                        next: self.updater.session().map_or(0, |s| s.next),
                    },
                },
            };
            let mut frame = [0u8; MAX_FRAME_LEN];
            let len = encode_frame(&response, &mut frame).map_err(|_| SerialError::Io)?;
            serial.write_all(frame.get(..len).unwrap_or(&[]))?;
        }
        Ok(n)
    }
}
