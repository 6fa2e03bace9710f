//! The firmware: boot, the SMP management endpoint, and the control loop's start, over
//! any [`NorFlash`].
//!
//! [`Firmware::handle`] answers one SMP request packet, whatever carried it (a UDP
//! datagram, a serial frame through [`SerialEndpoint`]); a response packet (operation 1
//! or 3) is never answered, so two servers cannot answer each other's answers forever:
//!
//! | command | what the firmware does |
//! | --- | --- |
//! | OS echo, MCUmgr parameters | answers |
//! | OS bootloader information | as Zephyr's MCUmgr for MCUboot: `bootloader: "MCUboot"`; with `query: "mode"`, mode 5 (direct XIP with revert: both slots run in place, the highest sequence boots, an unconfirmed test reverts) and `no-downgrade` |
//! | OS reset | answers, then [`Firmware::reset`]: reboot; a pending image boots in its test state, runs its self-test and is confirmed, or reverted when it fails |
//! | image state read | both slots' images: hash, version, bootable, pending, confirmed, active, permanent, from the slot table, which every flash change updates |
//! | image state write | as MCUmgr: a test with a staged image's hash marks it pending (the next reset tests it); `confirm` with its hash makes it pending and permanent (the next reset boots it confirmed); `confirm` without a hash (or with the running one's) confirms the running image |
//! | image upload | see [`crate::update`]; the last chunk commits the image as staged |
//! | image upload with `upgrade: true` | also refuses, at the first chunk and before any erase, an image whose header's version is not above the running image's (as Zephyr does) |
//! | statistics list, group data | the groups `drive`, `firmware` and `replan` ([`hwirl_core::wire::smp::stats`]): the drive the control loop reports ([`Firmware::report_drive`]) and its re-planning ([`Firmware::report_replan`]), boots, refused uploads, the security counter, the flash's erases (in total and of the sector erased most, counted by [`WearCounter`]) |
//! | file download, status (group 8) | the recorded drive as `/drive.csv` ([`crate::recorder`]), in chunks that fit a datagram; any other name is not found, every upload refused (read-only) |
//! | image erase | erases slot 1 (state-read's numbering: the slot that is not running), or the slot named, refusing the running one and any number but 0 and 1 (unless another client uploads to it) |
//!
//! One deviation from MCUmgr, for `smpmgr upgrade` (which sends an upload and then a
//! reset, with no state write unless given `--slot 1` or `--confirm`): an OS reset that
//! is the very next request after an upload completed (no other request, from any client,
//! between them) marks the uploaded image for a test first, as a state write "test" would.
//! A staged image is otherwise never booted: a power cycle, or a reset after any other
//! request, leaves it staged.
//!
//! The image buffer is the caller's (a `static` on a vehicle; [`MAX_IMAGE_LEN`] bytes holds
//! any image), passed to each call that needs it, so that the control loop can borrow the
//! booted image from it while the firmware state stays separately owned.
//!
//! [`MAX_IMAGE_LEN`]: hwirl_core::image::MAX_IMAGE_LEN

use embedded_storage::nor_flash::{NorFlash, ReadNorFlash};
use hwirl_core::highway::TrafficModel;
use hwirl_core::image::{Header as ImageHeader, ImageVersion, ValidImage};
use hwirl_core::wire::smp::{
    BUF_COUNT, BUF_SIZE, Header, ImageState, ImageStates, Request, Response, SmpError,
    mcuboot_mode, rc,
};
use hwirl_core::wire::{Boot, Digest, Slot, SlotState};

use crate::boot::{self, BootOutcome, Platform, against_counter};
use crate::control::{Controller, Pilot, SELF_TEST_SEED, SELF_TEST_STEPS, self_test};
use crate::counter;
use crate::layout;
use crate::recorder::{CHUNK_LEN, DriveRecord};
use crate::serial::Clock;
use crate::update::{self, ClientId, Refusal, Session, Step, Updater, target_slot};

/// The firmware's name and version.
pub const FIRMWARE_NAME: &str = concat!("hwirl-fw ", env!("CARGO_PKG_VERSION"));

/// The answer to a request whose packet (with `header`) is over the firmware's
/// [`BUF_SIZE`]-byte buffer: `MGMT_ERR_EMSGSIZE`, encoded into `out`; returns its length
/// (0 for a response packet, which is never answered).
pub fn oversized_answer(header: &Header, out: &mut [u8]) -> usize {
    if header.op.is_response() {
        return 0;
    }
    Response::error(
        rc::EMSGSIZE,
        format_args!("SMP packet over the {BUF_SIZE}-byte buffer"),
    )
    .encode(header, out)
    .unwrap_or(0)
}

/// What answering a packet led to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Answered {
    /// Bytes of the answer in the output buffer (0: no answer, the packet had no
    /// readable header).
    pub len: usize,
    /// A reset was asked for: send the answer, then call [`Firmware::reset`].
    pub reset: bool,
    /// The request was a refused upload chunk, and why (for the vehicle's log).
    pub refused: Option<Refusal>,
}

/// The firmware state: flash, platform, what booted, the identities of both slots'
/// images and the upload state machine. Fixed size, no heap.
#[derive(Debug)]
pub struct Firmware<F> {
    flash: WearCounter<F>,
    platform: Platform,
    booted: BootOutcome,
    updater: Updater,
    /// The slot the last request's upload committed: an OS reset as the next request
    /// marks it for a test (the `smpmgr upgrade` deviation, see the module docs).
    just_uploaded: Option<Slot>,
    /// Why the request being answered was refused, if it was an upload refused.
    refused: Option<Refusal>,
    /// The last self-test's outcome, until [`Firmware::take_self_test`].
    self_test: Option<SelfTest>,
    /// Boots, refusals and the drive, for the statistics.
    counts: Counts,
    /// The drive's latest steps, for the file group.
    record: DriveRecord,
}

/// A self-test's outcome (for the vehicle's log).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SelfTest {
    /// The tested image's sequence number.
    pub sequence: u64,
    /// Passed and confirmed (else reverted).
    pub passed: bool,
}

impl<F: NorFlash> Firmware<F> {
    /// The firmware before its first boot (it reports the fallback until
    /// [`Firmware::reboot`]). Keeps the flash even when that boot fails.
    pub const fn new(flash: F, platform: Platform) -> Self {
        Firmware {
            flash: WearCounter::new(flash),
            platform,
            booted: BootOutcome {
                boot: Boot::Fallback,
                slots: [SlotState::Empty; 2],
                image_len: 0,
                counter: 0,
                ids: [None, None],
            },
            updater: Updater::new(),
            just_uploaded: None,
            refused: None,
            self_test: None,
            counts: Counts::new(),
            record: DriveRecord::new(),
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
        self.updater = self.updater.rebooted();
        self.just_uploaded = None;
        self.self_test = None;
        self.counts.boots = self.counts.boots.saturating_add(1);
        // A boot drives the image's table again until a plan finishes.
        self.counts.replan = Default::default();
        // The boot's scan validated both slots and left the booted image in `buf`; their
        // identities come from that scan, not from reading and validating them again.
        self.booted = boot::boot(&mut self.flash, &self.platform, buf)?;
        Ok(())
    }

    /// What booted.
    pub const fn booted(&self) -> &BootOutcome {
        &self.booted
    }

    /// The identities of the images in slots A and B (`None`: no valid image).
    pub const fn image_ids(&self) -> &[Option<ImageId>; 2] {
        &self.booted.ids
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
        self.flash.inner()
    }

    /// The flash, mutably (for the harness: power cuts, statistics).
    pub fn flash_mut(&mut self) -> &mut F {
        self.flash.inner_mut()
    }

    /// Give the flash back (a power-off).
    pub fn into_flash(self) -> F {
        self.flash.into_inner()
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

    /// Confirm the running test image (after its self-test passed), and raise the
    /// security counter to its sequence number.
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
        let (slot, sequence) = (*slot, *sequence);
        if !boot::confirm(&mut self.flash, slot, self.platform.erased)? {
            return Ok(false);
        }
        *confirmed = true;
        if let Some(s) = self.booted.slots.get_mut(slot.index()) {
            *s = SlotState::Confirmed { sequence };
        }
        self.booted.counter = counter::raise(&mut self.flash, sequence)?;
        for s in &mut self.booted.slots {
            *s = against_counter(*s, self.booted.counter);
        }
        Ok(true)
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
        let tested = self.booted.sequence();
        let mut c = Controller::new(self.pilot(buf), TrafficModel::DEFAULT, SELF_TEST_SEED);
        if self_test(&mut c, clock, SELF_TEST_STEPS).is_err() {
            // The attempt flag is set: this boot reverts to the other slot.
            self.reboot(buf)?;
            self.self_test = tested.map(|sequence| SelfTest {
                sequence,
                passed: false,
            });
            return Ok(false);
        }
        let passed = self.confirm()?;
        self.self_test = tested.map(|sequence| SelfTest { sequence, passed });
        Ok(passed)
    }

    /// The last self-test's outcome, if one ran since the last call (for the log).
    pub fn take_self_test(&mut self) -> Option<SelfTest> {
        self.self_test.take()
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

    /// Answer one SMP request packet from `client` into `out` (at least [`BUF_SIZE`]
    /// bytes). A response packet (a read or write answer) is not answered.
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
            refused: None,
        };
        let Ok(header) = Header::decode(packet) else {
            return none;
        };
        if header.op.is_response() {
            // Answering an answer would let two servers (or one, to itself) ping-pong.
            return none;
        }
        if packet.len() > BUF_SIZE {
            // A transport passes a packet over the buffer on (cut after the buffer) so that
            // it is answered as too long, not as a truncated packet.
            return Answered {
                len: oversized_answer(&header, out),
                ..none
            };
        }
        self.refused = None;
        // A file download's data, cut from the recorded drive.
        let mut chunk = [0u8; CHUNK_LEN];
        let (response, reset) = match Request::decode(packet) {
            Ok((_, request)) => {
                let response = self.respond(&request, client, buf, clock, &mut chunk);
                let reset =
                    request == Request::Reset && !matches!(response, Response::Error { .. });
                (response, reset)
            }
            Err(e) => (Response::error(e.rc(), e), false),
        };
        let len = match response.encode(&header, out) {
            Ok(n) => n,
            Err(_) => Response::error(rc::ENOMEM, SmpError::TooLong)
                .encode(&header, out)
                .unwrap_or(0),
        };
        Answered {
            len,
            reset,
            refused: self.refused.take(),
        }
    }

    fn respond<'r, C: Clock>(
        &mut self,
        request: &Request<'r>,
        client: ClientId,
        buf: &mut [u8],
        clock: &mut C,
        chunk: &'r mut [u8],
    ) -> Response<'r> {
        let now = clock.now_us();
        // Only the request right after the upload's last chunk sees it (a chunk sent
        // again after a lost answer is still that upload).
        let just_uploaded = self.just_uploaded.take();
        match request {
            Request::Echo { d } => Response::Echo { r: d },
            Request::Reset => {
                if let Some(slot) = just_uploaded {
                    // The `smpmgr upgrade` deviation (module docs): test what was uploaded.
                    if let Err((code, reason)) = self.mark_test(slot) {
                        return Response::error(code, reason);
                    }
                }
                Response::Done
            }
            Request::Params => Response::Params {
                buf_size: BUF_SIZE as u32,
                buf_count: BUF_COUNT,
            },
            // As Zephyr's MCUmgr answers for MCUboot: the name, or the mode on query; the
            // firmware never boots or installs an older image (its security counter).
            Request::BootloaderInfo { query: None } => Response::Bootloader { name: "MCUboot" },
            Request::BootloaderInfo {
                query: Some("mode"),
            } => Response::BootMode {
                mode: mcuboot_mode::DIRECT_XIP_WITH_REVERT,
                no_downgrade: true,
            },
            Request::BootloaderInfo { query: Some(_) } => Response::error(
                rc::ENOENT,
                "bootloader information: the query has no answer",
            ),
            Request::StatList | Request::StatGroup { .. } => self.statistics_answer(request),
            Request::FileDownload { .. }
            | Request::FileUpload { .. }
            | Request::FileStatus { .. } => self.file_answer(request, client, chunk),
            Request::StateRead => Response::States(self.states()),
            Request::StateWrite { hash, confirm } => self.state_write(*hash, *confirm),
            Request::Erase { slot } => self.erase(*slot, client, now, buf, clock),
            Request::Upload(u) => {
                self.just_uploaded = just_uploaded;
                if u.image != 0 {
                    return Response::error(rc::EINVAL, "hwirl has one image (image 0)");
                }
                if u.off == 0
                    && u.upgrade
                    && let Some(version) = ImageHeader::declared_version(u.data)
                    && let Some(running) = self.running_version(buf)
                    && version <= running
                {
                    // Zephyr's `upgrade`: refuse an image that is not newer, before any
                    // erase.
                    return self.refuse(Refusal::NotNewer { version, running });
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
                    &self.booted,
                    buf,
                );
                if let Some(slot) = self.updater.take_erased() {
                    // An upload start erased it: what it held is gone (and what is written
                    // now is not committed until the last chunk).
                    self.forget(slot, SlotState::Incomplete);
                    self.just_uploaded = None;
                }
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
                if let Some(dst) = self.booted.ids.get_mut(slot.index()) {
                    *dst = id;
                }
                if let Some(s) = self.booted.slots.get_mut(slot.index()) {
                    *s = SlotState::Staged { sequence };
                }
                self.just_uploaded = Some(slot);
                Response::Upload {
                    off: len,
                    matched: matched.then_some(true),
                }
            }
            Step::Refused(r) => self.refuse(r),
        };
        // The last chunk read the received image into `buf`, over the running one: put
        // the running image back, so the control loop keeps driving with it.
        if !matches!(step, Step::Refused(Refusal::Busy)) && self.reload(buf).is_err() {
            return Response::error(rc::EUNKNOWN, Refusal::Flash);
        }
        answer
    }

    /// The answer to a refused upload (remembered for [`Answered::refused`]).
    fn refuse<'r>(&mut self, r: Refusal) -> Response<'r> {
        self.refused = Some(r);
        self.counts.refused = self.counts.refused.saturating_add(1);
        let code = match r {
            Refusal::Busy | Refusal::RateLimited { .. } => rc::EBUSY,
            Refusal::Digest => rc::ECORRUPT,
            Refusal::Image(_) | Refusal::Stale { .. } | Refusal::Revoked { .. } => {
                rc::EACCESSDENIED
            }
            Refusal::NotNewer { .. } => rc::EBADSTATE,
            Refusal::TooLong { .. } | Refusal::NoSession => rc::EINVAL,
            Refusal::Flash => rc::EUNKNOWN,
        };
        Response::error(code, r)
    }
}

mod file;
pub(crate) mod identity;
mod serial_endpoint;
mod slots;
mod stats;
pub use identity::{ImageId, image_id};
pub use serial_endpoint::{SERIAL_CLIENT, SerialEndpoint};
use stats::Counts;
pub use stats::{SECTORS, WearCounter};
