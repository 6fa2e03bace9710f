//! Tests of the firmware logic on the simulated flash: the SMP server (upload, state,
//! reset, erase), boot selection, test -> confirm -> revert, and the power-cut sweeps.

use std::string::{String, ToString};
use std::vec::Vec;

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::image::{
    EXAMPLE_SECRET_KEY, Header, ImageBuilder, ImageError, ImageVersion, MAX_IMAGE_LEN,
    POLICY_IMAGE_LEN, SigningKey, ValidImage, example_public_key, sha256,
};
use hwirl_core::simulator::Rng;
use hwirl_core::style::Style;
use hwirl_core::table::PackedPolicy;
use hwirl_core::wire::smp::{BUF_SIZE, Request, Response, Upload, rc};
use hwirl_core::wire::{Boot, Digest, MAX_SEQUENCE, Slot, SlotState, image_digest};

use crate::boot::Platform;
use crate::control::Pilot;
use crate::firmware::Firmware;
use crate::layout::FLASH_LEN;
use crate::serial::Clock;
use crate::sim::flash::SimFlash;
use crate::update::SESSION_IDLE_US;

/// A clock that advances by `step_us` at every reading.
struct FakeClock {
    now: u64,
    step_us: u64,
}

impl Clock for FakeClock {
    fn now_us(&mut self) -> u64 {
        self.now += self.step_us;
        self.now
    }
}

const FAST: FakeClock = FakeClock {
    now: 0,
    step_us: 10,
};

fn platform(erased: u8) -> Platform {
    Platform {
        key: example_public_key(),
        erased,
    }
}

/// MCUboot's image hash (its SHA256 TLV): what `image state-read` reports.
fn image_hash(image: &[u8]) -> Digest {
    *ValidImage::validate_unauthenticated(image)
        .unwrap()
        .contents()
        .hash()
}

/// A policy-only image of `style` with security counter `sequence` and version
/// 0.0.0+`sequence` (SMP reports it as `0.0.0.sequence`).
fn image(style: Style, sequence: u32) -> Vec<u8> {
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let mut buf = std::vec![0u8; POLICY_IMAGE_LEN];
    ImageBuilder::new(&PackedPolicy::from_policy(&style))
        .style(style.name())
        .sequence(sequence)
        .version(ImageVersion::new(0, 0, 0, sequence))
        .write_signed(&mut buf, &key)
        .unwrap();
    buf
}

/// An answer, owned.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Got {
    /// Upload progress (`off`).
    Off(u32),
    /// An error code and its reason.
    Err(u16, String),
    /// Anything else that succeeded.
    Ok,
}

/// The outcome of a whole update (upload, then reset).
#[derive(Clone, Debug, PartialEq, Eq)]
enum Outcome {
    /// What booted after the reset.
    Booted(Boot),
    /// The upload was refused.
    Refused(u16, String),
}

/// Sends SMP packets as client `client`, as smpclient does.
struct Host {
    seq: u8,
    client: u64,
    clock: FakeClock,
    chunk: usize,
}

impl Host {
    fn new() -> Host {
        Host {
            seq: 0,
            client: 1,
            clock: FAST,
            chunk: 512,
        }
    }

    fn send<F: NorFlash>(&mut self, fw: &mut Firmware<F>, r: Request<'_>, buf: &mut [u8]) -> Got {
        self.seq = self.seq.wrapping_add(1);
        let mut packet = [0u8; BUF_SIZE];
        let n = r.encode(self.seq, &mut packet).unwrap();
        let mut out = [0u8; BUF_SIZE];
        let a = fw.handle(&packet[..n], self.client, &mut out, buf, &mut self.clock);
        let (h, resp) = Response::decode(&out[..a.len]).unwrap();
        assert_eq!(h.seq, self.seq);
        if a.reset && fw.reset(buf, &mut self.clock).is_err() {
            // The power was cut during the reset.
            return Got::Err(0, "reset failed".to_string());
        }
        match resp {
            Response::Upload { off, .. } => Got::Off(off),
            Response::Error { rc, rsn } => Got::Err(rc, rsn.to_string()),
            _ => Got::Ok,
        }
    }

    /// Image state write of `img` by its hash: a test, or a confirm (permanent).
    fn mark<F: NorFlash>(
        &mut self,
        fw: &mut Firmware<F>,
        img: &[u8],
        confirm: bool,
        buf: &mut [u8],
    ) -> Got {
        let r = Request::StateWrite {
            hash: Some(image_hash(img)),
            confirm,
        };
        self.send(fw, r, buf)
    }

    /// Upload `img` from offset `off` on (announcing `sha`); the last answer.
    fn upload<F: NorFlash>(
        &mut self,
        fw: &mut Firmware<F>,
        img: &[u8],
        sha: [u8; 32],
        buf: &mut [u8],
    ) -> Got {
        let mut off = 0usize;
        loop {
            let end = (off + self.chunk).min(img.len());
            let u = Upload {
                image: 0,
                off: off as u32,
                data: &img[off..end],
                len: (off == 0).then_some(img.len() as u32),
                sha: (off == 0).then_some(sha),
                upgrade: false,
            };
            match self.send(fw, Request::Upload(u), buf) {
                Got::Off(n) if n as usize == img.len() => return Got::Off(n),
                Got::Off(n) => off = n as usize,
                other => return other,
            }
        }
    }

    /// The whole update as `smpmgr upgrade` does it: upload, then reset (which, right
    /// after an upload, tests the new image: it boots, self-tests and is confirmed).
    fn update<F: NorFlash>(&mut self, fw: &mut Firmware<F>, img: &[u8], buf: &mut [u8]) -> Outcome {
        match self.upload(fw, img, image_digest(img), buf) {
            Got::Off(_) => {}
            Got::Err(rc, rsn) => return Outcome::Refused(rc, rsn),
            Got::Ok => panic!("an upload answered without an offset"),
        }
        match self.send(fw, Request::Reset, buf) {
            Got::Ok => Outcome::Booted(fw.booted().boot.clone()),
            Got::Err(rc, rsn) => Outcome::Refused(rc, rsn),
            Got::Off(_) => panic!("a reset answered with an offset"),
        }
    }
}

fn booted_seq(fw: &Firmware<impl NorFlash>) -> Option<u64> {
    fw.booted().sequence()
}

/// A flash of the given model with `images` flashed in turn (each confirmed).
fn flashed<const W: usize>(erased: u8, images: &[Vec<u8>]) -> Vec<u8> {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let flash = SimFlash::<W>::in_memory(FLASH_LEN, erased, 1);
    let mut fw = Firmware::start(flash, platform(erased), &mut buf).unwrap();
    let mut host = Host::new();
    for img in images {
        let r = host.update(&mut fw, img, &mut buf);
        assert!(
            matches!(
                r,
                Outcome::Booted(Boot::Image {
                    confirmed: true,
                    ..
                })
            ),
            "{r:?}"
        );
    }
    fw.into_flash().contents().to_vec()
}

fn start(contents: Vec<u8>, buf: &mut [u8]) -> Firmware<SimFlash<4>> {
    Firmware::start(
        SimFlash::<4>::from_bytes(contents, 0xff, 1),
        platform(0xff),
        buf,
    )
    .unwrap()
}

fn refused(rc: u16, reason: &str) -> impl Fn(&Outcome) -> bool + '_ {
    move |o| matches!(o, Outcome::Refused(c, r) if *c == rc && r.contains(reason))
}

#[test]
fn an_empty_flash_boots_the_fallback_and_says_so() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let flash = SimFlash::<4>::in_memory(FLASH_LEN, 0xff, 1);
    let fw = Firmware::start(flash, platform(0xff), &mut buf).unwrap();
    assert_eq!(fw.booted().boot, Boot::Fallback);
    assert_eq!(fw.booted().slots, [SlotState::Empty; 2]);
    assert_eq!(fw.pilot(&buf), Pilot::Fallback);
    assert!(fw.states().is_empty());
}

#[test]
fn updates_alternate_slots_and_boot_the_highest_sequence() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let flash = SimFlash::<4>::in_memory(FLASH_LEN, 0xff, 1);
    let mut fw = Firmware::start(flash, platform(0xff), &mut buf).unwrap();
    let mut host = Host::new();
    for (seq, style, slot) in [
        (1, Style::LM3, Slot::A),
        (2, Style::MN, Slot::B),
        (5, Style::RN, Slot::A),
    ] {
        let r = host.update(&mut fw, &image(style, seq), &mut buf);
        let Outcome::Booted(Boot::Image {
            slot: s,
            sequence,
            style: name,
            confirmed,
        }) = r
        else {
            panic!("{r:?}");
        };
        assert_eq!(
            (s, sequence, name.as_str(), confirmed),
            (slot, u64::from(seq), style.name(), true)
        );
    }
    // Image states: the running image first (slot 0), each with its hash.
    let states = fw.states();
    assert_eq!(states.len(), 2);
    assert!(states[0].active && states[0].confirmed && states[0].slot == 0);
    assert_eq!(states[0].hash, image_hash(&image(Style::RN, 5)));
    assert_eq!(states[0].version.as_str(), "0.0.0.5");
    assert!(!states[1].active && states[1].slot == 1);
    // A power cycle boots the same image without writing anything.
    let contents = fw.into_flash().contents().to_vec();
    let mut flash = SimFlash::<4>::from_bytes(contents, 0xff, 1);
    flash.set_power_budget(Some(0));
    let fw = Firmware::start(flash, platform(0xff), &mut buf).unwrap();
    assert_eq!(booted_seq(&fw), Some(5));
    // The older image is below the security counter, which the confirm raised to 5.
    assert_eq!(
        fw.booted().slots,
        [
            SlotState::Confirmed { sequence: 5 },
            SlotState::Revoked {
                sequence: 2,
                counter: 5
            }
        ]
    );
    assert_eq!(fw.booted().counter, 5);
}

#[test]
fn a_tampered_image_is_refused_and_never_booted() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[image(Style::LM3, 1)]), &mut buf);
    // One bit of the policy changed, the SHA256 TLV recomputed, the signature left alone.
    let mut bad = image(Style::MN, 2);
    bad[300] ^= 0x01;
    let hashed = Header::read(&bad).unwrap().hashed_len();
    let hash = sha256(&bad[..hashed]);
    // The SHA256 TLV's value follows the TLV info and its own entry header.
    bad[hashed + 8..hashed + 40].copy_from_slice(&hash);
    let r = Host::new().update(&mut fw, &bad, &mut buf);
    assert!(refused(rc::EACCESSDENIED, "signature")(&r), "{r:?}");
    assert_eq!(booted_seq(&fw), Some(1));
    fw.reboot(&mut buf).unwrap();
    assert_eq!(booted_seq(&fw), Some(1));
    assert_eq!(fw.booted().slots[1], SlotState::Incomplete);
}

#[test]
fn refusals_name_the_problem() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[image(Style::LM3, 3)]), &mut buf);
    let mut host = Host::new();
    // A chunk with no upload begun.
    let u = Upload {
        image: 0,
        off: 512,
        data: &[0; 16],
        len: None,
        sha: None,
        upgrade: false,
    };
    assert!(
        matches!(host.send(&mut fw, Request::Upload(u), &mut buf), Got::Err(c, _) if c == rc::EINVAL)
    );
    // A stale sequence number.
    let r = host.update(&mut fw, &image(Style::MN, 3), &mut buf);
    assert!(refused(rc::EACCESSDENIED, "not above")(&r), "{r:?}");
    // Bytes that are not the announced sha.
    let img = image(Style::MN, 4);
    let r = host.upload(&mut fw, &img, [0; 32], &mut buf);
    assert!(matches!(r, Got::Err(c, _) if c == rc::ECORRUPT), "{r:?}");
    // Too long, and empty.
    for len in [10_000_000, 0] {
        let u = Upload {
            image: 0,
            off: 0,
            data: &[],
            len: Some(len),
            sha: None,
            upgrade: false,
        };
        assert!(
            matches!(host.send(&mut fw, Request::Upload(u), &mut buf), Got::Err(c, _) if c == rc::EINVAL)
        );
    }
    // An unknown hash in a state write; a test without a hash.
    let w = Request::StateWrite {
        hash: Some([1; 32]),
        confirm: false,
    };
    assert!(matches!(host.send(&mut fw, w, &mut buf), Got::Err(c, _) if c == rc::ENOENT));
    assert_eq!(booted_seq(&fw), Some(3));
}

/// Finding: `--seq 18446744073709551615` was accepted, after which no update could be
/// installed. The security counter is MCUboot's 32-bit TLV, so no image carries more than
/// [`MAX_SEQUENCE`] (the image builder takes a `u32`; `hwirl export` refuses more), and
/// the maximum itself still installs.
#[test]
fn the_largest_security_counter_installs() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[image(Style::LM3, 1)]), &mut buf);
    assert_eq!(MAX_SEQUENCE, u64::from(u32::MAX));
    let r = Host::new().update(&mut fw, &image(Style::MN, u32::MAX), &mut buf);
    assert!(matches!(r, Outcome::Booted(Boot::Image { sequence, .. }) if sequence == MAX_SEQUENCE));
}

#[test]
fn chunks_are_idempotent_and_an_upload_resumes_from_the_offset_answered() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = Firmware::start(
        SimFlash::<8>::in_memory(FLASH_LEN, 0x00, 1),
        platform(0x00),
        &mut buf,
    )
    .unwrap();
    let img = image(Style::LM2, 1);
    let sha = image_digest(&img);
    let mut host = Host::new();
    let up = |off: usize, len: usize, first: bool| {
        Request::Upload(Upload {
            image: 0,
            off: off as u32,
            data: &img[off..off + len],
            len: first.then_some(img.len() as u32),
            sha: first.then_some(sha),
            upgrade: false,
        })
    };
    assert_eq!(
        host.send(&mut fw, up(0, 512, true), &mut buf),
        Got::Off(512)
    );
    // The same chunk again: answered, not written twice.
    assert_eq!(
        host.send(&mut fw, up(0, 512, false), &mut buf),
        Got::Off(512)
    );
    // A gap: answered with the offset expected.
    assert_eq!(
        host.send(&mut fw, up(1024, 512, false), &mut buf),
        Got::Off(512)
    );
    // A chunk that is not whole words: the whole words are written, the rest waits.
    assert_eq!(
        host.send(&mut fw, up(512, 13, false), &mut buf),
        Got::Off(520)
    );
    // An overlapping chunk writes only the new part.
    assert_eq!(
        host.send(&mut fw, up(256, 512, false), &mut buf),
        Got::Off(768)
    );
    // The link breaks; the client starts again at offset 0 with the same sha and is
    // told where to go on.
    assert_eq!(
        host.send(&mut fw, up(0, 512, true), &mut buf),
        Got::Off(768)
    );
    assert_eq!(
        host.send(&mut fw, up(768, 512, false), &mut buf),
        Got::Off(1280)
    );
    let last = img.len() - 1280;
    assert_eq!(
        host.send(&mut fw, up(1280, last, false), &mut buf),
        Got::Off(img.len() as u32)
    );
    assert_eq!(fw.booted().slots[0], SlotState::Staged { sequence: 1 });
    assert_eq!(host.send(&mut fw, Request::Reset, &mut buf), Got::Ok);
    assert!(matches!(
        fw.booted().boot,
        Boot::Image {
            sequence: 1,
            confirmed: true,
            ..
        }
    ));
}

/// Finding: after a dropped client, another client could append chunks to the paused
/// update. An upload belongs to the client that began it until it completes or that
/// client has been silent for `SESSION_IDLE_US`.
#[test]
fn an_upload_belongs_to_its_client_until_it_times_out() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[image(Style::LM3, 1)]), &mut buf);
    let img = image(Style::MN, 2);
    let mut first = Host::new();
    let u = Upload {
        image: 0,
        off: 0,
        data: &img[..512],
        len: Some(img.len() as u32),
        sha: Some(image_digest(&img)),
        upgrade: false,
    };
    assert_eq!(
        first.send(&mut fw, Request::Upload(u), &mut buf),
        Got::Off(512)
    );
    let mut other = Host::new();
    other.client = 2;
    other.clock.now = first.clock.now;
    let next = Upload {
        off: 512,
        data: &img[512..1024],
        len: None,
        sha: None,
        ..u
    };
    let busy = other.send(&mut fw, Request::Upload(next), &mut buf);
    assert!(matches!(busy, Got::Err(c, _) if c == rc::EBUSY), "{busy:?}");
    assert!(
        matches!(other.send(&mut fw, Request::Erase { slot: None }, &mut buf), Got::Err(c, _) if c == rc::EBUSY)
    );
    // Its own client goes on.
    assert_eq!(
        first.send(&mut fw, Request::Upload(next), &mut buf),
        Got::Off(1024)
    );
    // Silent past the timeout: the other client may take the upload over and resume it.
    other.clock.now = first.clock.now + SESSION_IDLE_US;
    assert_eq!(
        other.send(&mut fw, Request::Upload(u), &mut buf),
        Got::Off(1024)
    );
    let r = other.update(&mut fw, &img, &mut buf);
    assert!(
        matches!(r, Outcome::Booted(Boot::Image { sequence: 2, .. })),
        "{r:?}"
    );
}

/// Finding: with a wrong `--pubkey`, a refused update erased the only valid image (a
/// fallback boot treated slot A as the running slot), so the vehicle then drove the
/// fallback even with the right key.
#[test]
fn a_refused_update_never_erases_the_only_valid_image() {
    let contents = flashed::<4>(0xff, &[image(Style::LM3, 1)]);
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let wrong = Platform {
        key: SigningKey::from_bytes(&[5; 32]).verifying_key(),
        erased: 0xff,
    };
    let flash = SimFlash::<4>::from_bytes(contents, 0xff, 1);
    let mut fw = Firmware::start(flash, wrong, &mut buf).unwrap();
    assert_eq!(fw.booted().boot, Boot::Fallback);
    let r = Host::new().update(&mut fw, &image(Style::MN, 2), &mut buf);
    assert!(
        refused(rc::EACCESSDENIED, "signed for another key")(&r),
        "{r:?}"
    );
    // With the right key, the first image still boots.
    let fw = start(fw.into_flash().contents().to_vec(), &mut buf);
    assert_eq!(booted_seq(&fw), Some(1));
}

/// Finding (issue 25): `permanent` was reported by state-write but never by state-read,
/// and an upload alone made the image boot at the next reset. As MCUmgr defines them: an
/// upload stages the image; a test marks it pending; a confirm by hash makes it pending
/// and permanent, and state-read says so.
#[test]
fn an_upload_stages_and_state_write_marks_it_pending_or_permanent() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[image(Style::LM3, 1)]), &mut buf);
    let mut host = Host::new();
    let img = image(Style::MN, 2);
    assert!(matches!(
        host.upload(&mut fw, &img, image_digest(&img), &mut buf),
        Got::Off(_)
    ));
    let states = fw.states();
    assert!(states[1].bootable && !states[1].pending && !states[1].active);
    // Staged: a power cycle (or any reset but the one right after the upload) keeps the
    // running image.
    fw.reboot(&mut buf).unwrap();
    assert_eq!(booted_seq(&fw), Some(1));
    assert_eq!(fw.booted().slots[1], SlotState::Staged { sequence: 2 });
    assert!(!fw.states()[1].pending);
    // Test by hash: pending.
    assert_eq!(host.mark(&mut fw, &img, false, &mut buf), Got::Ok);
    assert!(fw.states()[1].pending && !fw.states()[1].permanent);
    // Confirm by hash: pending and permanent, in state-read too.
    assert_eq!(host.mark(&mut fw, &img, true, &mut buf), Got::Ok);
    let states = fw.states();
    assert!(states[1].pending && states[1].permanent && !states[1].confirmed);
    fw.reboot(&mut buf).unwrap();
    assert!(matches!(
        fw.booted().boot,
        Boot::Image {
            sequence: 2,
            confirmed: true,
            ..
        }
    ));
    let states = fw.states();
    assert!(states[0].active && states[0].confirmed && !states[0].permanent);
    // The older image cannot be marked for test: it is below the security counter.
    let old = image(Style::LM3, 1);
    assert!(
        matches!(host.mark(&mut fw, &old, false, &mut buf), Got::Err(c, r) if c == rc::EBADSTATE && r.contains("security counter"))
    );
    assert_eq!(
        host.send(&mut fw, Request::Erase { slot: None }, &mut buf),
        Got::Ok
    );
    assert_eq!(fw.states().len(), 1);
    assert!(matches!(
        host.send(&mut fw, Request::Erase { slot: Some(0) }, &mut buf),
        Got::Err(..)
    ));
    fw.reboot(&mut buf).unwrap();
    assert_eq!(fw.booted().slots[0], SlotState::Empty);
    assert_eq!(booted_seq(&fw), Some(2));
}

/// MCUmgr's test -> confirm -> revert: a test image boots once; unconfirmed, it reverts;
/// confirmed over SMP (or by its self-test), it stays.
#[test]
fn a_tested_image_that_is_not_confirmed_reverts_and_state_write_confirms_it() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[image(Style::LM3, 1)]), &mut buf);
    let mut host = Host::new();
    let img = image(Style::MN, 2);
    host.upload(&mut fw, &img, image_digest(&img), &mut buf);
    assert_eq!(host.mark(&mut fw, &img, false, &mut buf), Got::Ok);
    // A reboot without the self-test: the image runs in its test state.
    fw.reboot(&mut buf).unwrap();
    assert!(matches!(
        fw.booted().boot,
        Boot::Image {
            sequence: 2,
            confirmed: false,
            ..
        }
    ));
    let states = fw.states();
    assert!(states[0].active && !states[0].confirmed);
    assert!(!states[1].active && states[1].confirmed);
    // Not confirmed: the next boot reverts, and the counter was never raised.
    fw.reboot(&mut buf).unwrap();
    assert_eq!(booted_seq(&fw), Some(1));
    assert_eq!(fw.booted().slots[1], SlotState::Attempted { sequence: 2 });
    assert_eq!(fw.booted().counter, 1);
    // Again, now confirmed over SMP while it runs its test.
    let img = image(Style::MN, 3);
    host.upload(&mut fw, &img, image_digest(&img), &mut buf);
    assert_eq!(host.mark(&mut fw, &img, false, &mut buf), Got::Ok);
    fw.reboot(&mut buf).unwrap();
    let confirm = Request::StateWrite {
        hash: None,
        confirm: true,
    };
    assert_eq!(host.send(&mut fw, confirm, &mut buf), Got::Ok);
    assert_eq!(fw.booted().counter, 3);
    fw.reboot(&mut buf).unwrap();
    assert!(matches!(
        fw.booted().boot,
        Boot::Image {
            sequence: 3,
            confirmed: true,
            ..
        }
    ));
}

/// The deviation for `smpmgr upgrade` (upload, then reset, no state write): the reset
/// right after an upload tests the uploaded image; any request between them (a state
/// read, an echo) keeps it staged.
#[test]
fn a_reset_right_after_an_upload_tests_it_and_any_request_between_keeps_it_staged() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[image(Style::LM3, 1)]), &mut buf);
    let mut host = Host::new();
    let img = image(Style::MN, 2);
    for between in [Request::StateRead, Request::Echo { d: "x" }] {
        host.upload(&mut fw, &img, image_digest(&img), &mut buf);
        assert_eq!(host.send(&mut fw, between, &mut buf), Got::Ok);
        assert_eq!(host.send(&mut fw, Request::Reset, &mut buf), Got::Ok);
        assert_eq!(booted_seq(&fw), Some(1));
        assert_eq!(fw.booted().slots[1], SlotState::Staged { sequence: 2 });
    }
    let img = image(Style::MN, 3);
    assert!(matches!(
        host.update(&mut fw, &img, &mut buf),
        Outcome::Booted(Boot::Image {
            sequence: 3,
            confirmed: true,
            ..
        })
    ));
}

/// Finding (issue 25): the firmware answered SMP *response* packets with an error
/// response, so one spoofed datagram made two servers (or one, to itself) ping-pong
/// forever. A response, read or write, known command or not, is never answered.
#[test]
fn a_response_packet_is_never_answered() {
    use hwirl_core::wire::smp::{Header, Op, group, os};
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[]), &mut buf);
    let mut out = [0u8; BUF_SIZE];
    let mut clock = FAST;
    for op in [Op::Read, Op::Write] {
        for (group, id) in [(group::OS, os::ECHO), (group::IMAGE, 0), (2, 0), (64, 9)] {
            let request = Header {
                op,
                version: 1,
                flags: 0,
                len: 0,
                group,
                seq: 5,
                id,
            };
            let mut packet = [0u8; 128];
            // What a server answers (an error reply to an unknown command, say) ...
            let n = Response::error(rc::ENOTSUP, "unsupported")
                .encode(&request, &mut packet)
                .unwrap();
            assert!(Header::decode(&packet).unwrap().op.is_response());
            // ... sent to a server is not answered.
            let a = fw.handle(&packet[..n], 1, &mut out, &mut buf, &mut clock);
            assert_eq!(a.len, 0, "answered a response {op:?} {group}/{id}");
            let n = Response::Done.encode(&request, &mut packet).unwrap();
            assert_eq!(
                fw.handle(&packet[..n], 1, &mut out, &mut buf, &mut clock)
                    .len,
                0
            );
        }
    }
    // Requests still are.
    let mut packet = [0u8; 64];
    let n = Request::Echo { d: "hi" }.encode(3, &mut packet).unwrap();
    assert!(
        fw.handle(&packet[..n], 1, &mut out, &mut buf, &mut clock)
            .len
            > 0
    );
}

/// The image states a freshly booted firmware reports for the same flash: the flash's
/// truth.
fn states_from_flash(fw: &Firmware<SimFlash<4>>) -> hwirl_core::wire::smp::ImageStates {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut flash = SimFlash::<4>::from_bytes(fw.flash().contents().to_vec(), 0xff, 1);
    // A boot with no budget must not need to write for this comparison.
    flash.set_power_budget(Some(0));
    let mut again = Firmware::new(flash, platform(0xff));
    again.reboot(&mut buf).unwrap();
    again.states()
}

/// Finding (issue 25): `image state-read` listed an image that was already erased: an
/// upload start erases the other slot, but the slot table in RAM was not updated (nor
/// after a partial or refused upload). State-read tells the flash's truth.
#[test]
fn state_read_tells_the_flash_truth_after_an_upload_starts_or_fails() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[image(Style::LM3, 1)]), &mut buf);
    let mut host = Host::new();
    let staged = image(Style::MN, 2);
    host.upload(&mut fw, &staged, image_digest(&staged), &mut buf);
    assert_eq!(fw.states().len(), 2);
    assert_eq!(fw.states(), states_from_flash(&fw));
    // The first chunk of another image erases slot B: seq 2 is gone.
    let next = image(Style::RN, 3);
    let first = Upload {
        image: 0,
        off: 0,
        data: &next[..512],
        len: Some(next.len() as u32),
        sha: Some(image_digest(&next)),
        upgrade: false,
    };
    assert_eq!(
        host.send(&mut fw, Request::Upload(first), &mut buf),
        Got::Off(512)
    );
    assert_eq!(fw.states().len(), 1, "{:?}", fw.states());
    assert_eq!(fw.booted().slots[1], SlotState::Incomplete);
    assert_eq!(fw.states(), states_from_flash(&fw));
    // A whole upload that is refused at the end (a wrong sha) leaves nothing either.
    let r = host.upload(&mut fw, &next, [7; 32], &mut buf);
    assert!(matches!(r, Got::Err(c, _) if c == rc::ECORRUPT), "{r:?}");
    assert_eq!(fw.states().len(), 1);
    assert_eq!(fw.states(), states_from_flash(&fw));
}

/// Finding (issue 25): with both slots bad, a signed sequence-2 image was accepted after
/// sequence 11 had been confirmed. Nothing below the security counter installs, whatever
/// happened to the slots; the counter's own value installs again.
#[test]
fn with_both_slots_bad_an_image_below_the_security_counter_is_refused() {
    let mut contents = flashed::<4>(0xff, &[image(Style::LM3, 10), image(Style::MN, 11)]);
    for slot in Slot::ALL {
        contents[crate::layout::slot_start(slot) as usize + 500] ^= 0x01;
    }
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(contents, &mut buf);
    assert_eq!(fw.booted().boot, Boot::Fallback);
    assert_eq!(fw.booted().counter, 11);
    let mut host = Host::new();
    let r = host.update(&mut fw, &image(Style::RN, 2), &mut buf);
    assert!(
        refused(rc::EACCESSDENIED, "security counter (11)")(&r),
        "{r:?}"
    );
    assert_eq!(fw.booted().boot, Boot::Fallback);
    let r = host.update(&mut fw, &image(Style::RN, 11), &mut buf);
    assert!(
        matches!(
            r,
            Outcome::Booted(Boot::Image {
                sequence: 11,
                confirmed: true,
                ..
            })
        ),
        "{r:?}"
    );
}

/// A cut while the counter is raised, after the confirm flag: the next boot raises it.
#[test]
fn a_confirmed_image_above_the_counter_raises_it_at_boot() {
    let contents = flashed::<4>(0xff, &[image(Style::LM3, 1)]);
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(contents, &mut buf);
    let img = image(Style::MN, 4);
    let mut host = Host::new();
    host.upload(&mut fw, &img, image_digest(&img), &mut buf);
    // Permanent: the confirm flag is written now, the counter raised when it boots.
    assert_eq!(host.mark(&mut fw, &img, true, &mut buf), Got::Ok);
    assert_eq!(crate::counter::read(fw.flash_mut()).unwrap().value, 1);
    fw.reboot(&mut buf).unwrap();
    assert_eq!(booted_seq(&fw), Some(4));
    assert_eq!(fw.booted().counter, 4);
    assert_eq!(crate::counter::read(fw.flash_mut()).unwrap().value, 4);
}

/// Finding (issue 25): an upload's `upgrade: true` was ignored. As Zephyr does, an image
/// whose version is not above the running one's is refused at the first chunk, before
/// anything is erased; without the flag only the sequence rules apply.
#[test]
fn an_upgrade_upload_of_an_image_that_is_not_newer_is_refused_before_any_erase() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[image(Style::LM3, 3)]), &mut buf);
    let mut host = Host::new();
    let staged = image(Style::MN, 4);
    host.upload(&mut fw, &staged, image_digest(&staged), &mut buf);
    // Version 0.0.0.2 (sequence 5 would pass the sequence rules) below the running 0.0.0.3.
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let mut older = std::vec![0u8; POLICY_IMAGE_LEN];
    ImageBuilder::new(&PackedPolicy::from_policy(&Style::RN))
        .style("RN")
        .sequence(5)
        .version(ImageVersion::new(0, 0, 0, 2))
        .write_signed(&mut older, &key)
        .unwrap();
    let first = |upgrade| Upload {
        image: 0,
        off: 0,
        data: &older[..512],
        len: Some(older.len() as u32),
        sha: Some(image_digest(&older)),
        upgrade,
    };
    let r = host.send(&mut fw, Request::Upload(first(true)), &mut buf);
    assert!(
        matches!(&r, Got::Err(c, rsn) if *c == rc::EBADSTATE && rsn.contains("not newer than the running 0.0.0+3")),
        "{r:?}"
    );
    // Nothing was erased: the staged image is still there.
    assert_eq!(fw.booted().slots[1], SlotState::Staged { sequence: 4 });
    assert_eq!(fw.states(), states_from_flash(&fw));
    assert_eq!(
        host.send(&mut fw, Request::Upload(first(false)), &mut buf),
        Got::Off(512)
    );
}

/// Finding (issue 25): image erase took any slot number as "the other slot". It numbers
/// slots as state-read does (0 the running one, refused; 1 the other) and refuses others.
#[test]
fn image_erase_numbers_slots_as_state_read_and_range_checks_them() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[image(Style::LM3, 1)]), &mut buf);
    let mut host = Host::new();
    let staged = image(Style::MN, 2);
    host.upload(&mut fw, &staged, image_digest(&staged), &mut buf);
    for n in [2, 7, u32::MAX] {
        let r = host.send(&mut fw, Request::Erase { slot: Some(n) }, &mut buf);
        assert!(
            matches!(r, Got::Err(c, _) if c == rc::EINVAL),
            "slot {n}: {r:?}"
        );
    }
    assert_eq!(fw.states().len(), 2);
    let r = host.send(&mut fw, Request::Erase { slot: Some(0) }, &mut buf);
    assert!(matches!(r, Got::Err(c, _) if c == rc::EBADSTATE), "{r:?}");
    assert_eq!(
        host.send(&mut fw, Request::Erase { slot: Some(1) }, &mut buf),
        Got::Ok
    );
    assert_eq!(fw.states().len(), 1);
    assert_eq!(fw.states(), states_from_flash(&fw));
}

/// Finding (issue 25): a UDP datagram over the buffer arrived cut and was answered as a
/// truncated packet, a serial frame over it not at all. Both are answered EMSGSIZE.
#[test]
fn a_packet_over_the_buffer_is_answered_emsgsize() {
    use crate::firmware::SerialEndpoint;
    use crate::serial::{Serial, SerialError};
    use hwirl_core::wire::serial::encode_frame;
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[]), &mut buf);
    let mut out = [0u8; BUF_SIZE];
    let mut clock = FAST;
    let text = "x".repeat(3000);
    let mut big = std::vec![0u8; 4096];
    let n = Request::Echo { d: &text }.encode(9, &mut big).unwrap();
    // What a transport with a buffer one byte larger than BUF_SIZE receives of it.
    let a = fw.handle(&big[..BUF_SIZE + 1], 1, &mut out, &mut buf, &mut clock);
    let (h, r) = Response::decode(&out[..a.len]).unwrap();
    assert_eq!(h.seq, 9);
    assert!(
        matches!(r, Response::Error { rc: c, .. } if c == rc::EMSGSIZE),
        "{r:?}"
    );
    // Over the serial port: a frame of the whole packet.
    struct Port {
        input: Vec<u8>,
        output: Vec<u8>,
    }
    impl Serial for Port {
        fn read(&mut self, b: &mut [u8]) -> Result<usize, SerialError> {
            let n = b.len().min(self.input.len());
            b[..n].copy_from_slice(&self.input[..n]);
            self.input.drain(..n);
            Ok(n)
        }
        fn write_all(&mut self, b: &[u8]) -> Result<(), SerialError> {
            self.output.extend_from_slice(b);
            Ok(())
        }
    }
    let mut port = Port {
        input: Vec::new(),
        output: Vec::new(),
    };
    // `encode_frame` refuses a packet over a frame: frame it by hand as a client would.
    assert!(encode_frame(&big[..n], &mut |_| Ok::<(), ()>(())).is_err());
    let mut framed = std::vec![0x06, 0x09];
    let mut body = ((n + 2) as u16).to_be_bytes().to_vec();
    body.extend_from_slice(&big[..n]);
    body.extend_from_slice(&[0, 0]);
    let mut b64 = std::vec![0u8; body.len() * 2];
    let m = {
        use base64::Engine as _;
        base64::engine::general_purpose::STANDARD
            .encode_slice(&body, &mut b64)
            .unwrap()
    };
    framed.extend_from_slice(&b64[..m]);
    framed.push(b'\n');
    port.input = framed;
    let mut endpoint = SerialEndpoint::new();
    while !port.input.is_empty() {
        endpoint
            .poll(&mut fw, &mut port, &mut buf, &mut clock)
            .unwrap();
    }
    let mut decoder = hwirl_core::wire::serial::SerialDecoder::new();
    let mut answers = Vec::new();
    for &b in &port.output {
        if let Some(Ok(p)) = decoder.push(b) {
            answers.push(p.to_vec());
        }
    }
    assert_eq!(answers.len(), 1, "{:?}", port.output);
    assert!(matches!(
        Response::decode(&answers[0]).unwrap().1,
        Response::Error { rc: c, .. } if c == rc::EMSGSIZE
    ));
}

/// Finding (issue 25): bootloader information (OS group, id 8) was answered ENOTSUP. As
/// Zephyr's MCUmgr answers it for MCUboot: its name, and on `query: "mode"` its mode.
#[test]
fn bootloader_information_is_answered_as_zephyr_does() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[]), &mut buf);
    let mut out = [0u8; BUF_SIZE];
    let mut clock = FAST;
    let mut ask = |query| {
        let mut packet = [0u8; 64];
        let n = Request::BootloaderInfo { query }
            .encode(1, &mut packet)
            .unwrap();
        let a = fw.handle(&packet[..n], 1, &mut out, &mut buf, &mut clock);
        std::format!("{:?}", Response::decode(&out[..a.len]).unwrap().1)
    };
    assert_eq!(ask(None), "Bootloader { name: \"MCUboot\" }");
    assert_eq!(
        ask(Some("mode")),
        "BootMode { mode: 5, no_downgrade: true }"
    );
    assert!(ask(Some("colour")).contains(&std::format!("rc: {}", rc::ENOENT)));
}

#[test]
fn echo_parameters_and_bad_packets() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[]), &mut buf);
    let mut out = [0u8; BUF_SIZE];
    let mut clock = FAST;
    let mut packet = [0u8; 64];
    let n = Request::Echo { d: "hi" }.encode(3, &mut packet).unwrap();
    let a = fw.handle(&packet[..n], 1, &mut out, &mut buf, &mut clock);
    assert_eq!(
        Response::decode(&out[..a.len]).unwrap().1,
        Response::Echo { r: "hi" }
    );
    let n = Request::Params.encode(4, &mut packet).unwrap();
    let a = fw.handle(&packet[..n], 1, &mut out, &mut buf, &mut clock);
    assert!(
        matches!(Response::decode(&out[..a.len]).unwrap().1, Response::Params { buf_size, .. } if buf_size as usize == BUF_SIZE)
    );
    // An unknown command is answered ENOTSUP; a short packet is not answered.
    let settings = [0u8, 0, 0, 1, 0, 3, 9, 0, 0xa0];
    let a = fw.handle(&settings, 1, &mut out, &mut buf, &mut clock);
    assert!(
        matches!(Response::decode(&out[..a.len]).unwrap().1, Response::Error { rc: c, .. } if c == rc::ENOTSUP)
    );
    assert_eq!(fw.handle(&[1, 2], 1, &mut out, &mut buf, &mut clock).len, 0);
}

#[test]
fn an_image_that_fails_its_self_test_is_reverted() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[image(Style::LM3, 1)]), &mut buf);
    // A clock on which every control step takes 0.2 s: the self-test overruns.
    let mut host = Host::new();
    host.clock.step_us = 200_000;
    let r = host.update(&mut fw, &image(Style::MN, 2), &mut buf);
    assert!(
        matches!(r, Outcome::Booted(Boot::Image { sequence: 1, .. })),
        "{r:?}"
    );
    assert_eq!(fw.booted().slots[1], SlotState::Attempted { sequence: 2 });
    // And it stays reverted over a power cycle.
    fw.reboot(&mut buf).unwrap();
    assert_eq!(booted_seq(&fw), Some(1));
    // A later update replaces it.
    let r = Host::new().update(&mut fw, &image(Style::MN, 3), &mut buf);
    assert!(
        matches!(
            r,
            Outcome::Booted(Boot::Image {
                sequence: 3,
                slot: Slot::B,
                ..
            })
        ),
        "{r:?}"
    );
}

/// Finding (issue 25): rollback was checked only against the running image, so one bit
/// flipped in the newer slot booted the older image. The security counter, raised when
/// the newer image was confirmed, keeps the older one from ever booting again.
#[test]
fn a_damaged_slot_is_never_used_and_the_older_image_below_the_counter_never_boots() {
    let mut contents = flashed::<4>(0xff, &[image(Style::LM3, 1), image(Style::MN, 2)]);
    // Flip one bit inside slot B's image (a policy byte).
    let b = crate::layout::slot_start(Slot::B) as usize;
    contents[b + 500] ^= 0x40;
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let fw = start(contents.clone(), &mut buf);
    assert_eq!(fw.booted().boot, Boot::Fallback);
    assert_eq!(fw.booted().counter, 2);
    assert_eq!(
        fw.booted().slots,
        [
            SlotState::Revoked {
                sequence: 1,
                counter: 2
            },
            SlotState::Invalid {
                error: ImageError::Hash
            }
        ]
    );
    assert!(fw.states().iter().all(|s| !s.bootable && !s.active));
    // Both damaged: the fallback.
    let a = crate::layout::slot_start(Slot::A) as usize;
    contents[a + 20] ^= 0x01;
    let fw = start(contents, &mut buf);
    assert_eq!(fw.booted().boot, Boot::Fallback);
    // Images signed with another key are not booted either.
    let other = Platform {
        key: SigningKey::from_bytes(&[5; 32]).verifying_key(),
        erased: 0xff,
    };
    let contents = flashed::<4>(0xff, &[image(Style::LM3, 1)]);
    let fw = Firmware::start(
        SimFlash::<4>::from_bytes(contents, 0xff, 1),
        other,
        &mut buf,
    )
    .unwrap();
    assert_eq!(fw.booted().boot, Boot::Fallback);
    assert_eq!(
        fw.booted().slots[0],
        SlotState::Invalid {
            error: ImageError::KeyHash
        }
    );
}

/// Found while writing the `frame_decode` fuzz target: the last chunk reads the received
/// image into the image buffer to validate it, over the running image, and a refused
/// update left it there, so the control loop would have driven with the refused image
/// while reporting the running one.
#[test]
fn a_refused_update_leaves_the_running_image_in_the_buffer() {
    let contents = flashed::<4>(0xff, &[image(Style::LM3, 1), image(Style::MN, 2)]);
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(contents, &mut buf);
    let mut tampered = image(Style::RN, 3);
    tampered[400] ^= 0x02;
    for img in [image(Style::LM3, 1), tampered] {
        let r = Host::new().update(&mut fw, &img, &mut buf);
        assert!(matches!(r, Outcome::Refused(..)), "{r:?}");
        match fw.pilot(&buf) {
            Pilot::Image(i) => assert_eq!((i.sequence(), i.style_name()), (2, "MN")),
            Pilot::Fallback => panic!("the running image is gone from the buffer"),
        }
    }
}

/// Found while writing the `flash_session` fuzz target: a power cut right after an
/// update's commit record leaves the new image pending; the next boot runs it in its test
/// state before any self-test. An upload begun then erased the other slot, the confirmed
/// image the test would revert to, so a second cut left nothing bootable.
#[test]
fn an_update_begun_during_a_test_boot_settles_the_test_first() {
    let old = flashed::<4>(0xff, &[image(Style::LM3, 1)]);
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(old, &mut buf);
    let img = image(Style::MN, 2);
    let mut host = Host::new();
    host.upload(&mut fw, &img, image_digest(&img), &mut buf);
    assert_eq!(host.mark(&mut fw, &img, false, &mut buf), Got::Ok);
    // A power cycle (no self-test yet): the new image runs in its test state.
    let mut fw = start(fw.into_flash().contents().to_vec(), &mut buf);
    assert!(matches!(
        fw.booted().boot,
        Boot::Image {
            sequence: 2,
            confirmed: false,
            ..
        }
    ));
    // An upload begins, and the power fails while it erases slot A.
    fw.flash_mut().set_power_budget(Some(6_000));
    let img = image(Style::RN, 3);
    Host::new().upload(&mut fw, &img, image_digest(&img), &mut buf);
    let mut flash = fw.into_flash();
    assert!(flash.is_off());
    flash.power_on();
    let fw = Firmware::start(flash, platform(0xff), &mut buf).unwrap();
    // The upload confirmed the running image before erasing the other slot.
    assert_eq!(fw.booted().slots[1], SlotState::Confirmed { sequence: 2 });
    assert_eq!(booted_seq(&fw), Some(2));
}

/// Cut points survived by a sweep, and which image booted after them.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Survived {
    pub points: u64,
    pub old: u64,
    pub new: u64,
}

/// One life of the vehicle: power on (boot; a test image runs its self-test and is
/// confirmed, as the control loop does), then the host's whole update of `new` unless it
/// already runs. Returns the flash, powered on again if its budget cut it.
fn life<const W: usize>(flash: SimFlash<W>, erased: u8, new: &[u8], buf: &mut [u8]) -> SimFlash<W> {
    let mut fw = Firmware::new(flash, platform(erased));
    let mut clock = FAST;
    let up = fw.reboot(buf).is_ok() && fw.test_and_confirm(buf, &mut clock).is_ok();
    if up && booted_seq(&fw) != Some(2) {
        Host::new().update(&mut fw, new, buf);
    }
    let mut f = fw.into_flash();
    f.power_on();
    f
}

/// Power on after the cuts: boot must find the old or the new image, valid.
fn check_after_cuts<const W: usize>(
    contents: Vec<u8>,
    erased: u8,
    buf: &mut [u8],
    s: &mut Survived,
) -> Vec<u8> {
    let flash = SimFlash::<W>::from_bytes(contents, erased, 3);
    let fw = Firmware::start(flash, platform(erased), buf).unwrap();
    let seq = booted_seq(&fw);
    match fw.pilot(buf) {
        Pilot::Image(img) => assert_eq!(Some(img.sequence()), seq),
        Pilot::Fallback => panic!("nothing booted although an old image existed"),
    }
    match seq {
        Some(1) => s.old += 1,
        Some(2) => s.new += 1,
        other => panic!("booted {other:?}"),
    }
    s.points += 1;
    fw.into_flash().contents().to_vec()
}

/// The exhaustive sweep: every byte operation of an update (erases, image writes, commit
/// record, attempt and confirm flags) is a cut point; after each, a reboot must boot the
/// old or the new image, and a retried update must then succeed.
pub(crate) fn sweep<const W: usize>(erased: u8, stride: u64) -> (u64, Survived) {
    let new = image(Style::MN, 2);
    let initial = flashed::<W>(erased, &[image(Style::LM3, 1)]);
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    // Count the byte operations of an uncut update.
    let total = life(
        SimFlash::<W>::from_bytes(initial.clone(), erased, 1),
        erased,
        &new,
        &mut buf,
    )
    .ops();
    let mut s = Survived::default();
    let mut k = 0;
    while k < total {
        let mut f = SimFlash::<W>::from_bytes(initial.clone(), erased, k);
        f.set_power_budget(Some(k));
        let contents = life(f, erased, &new, &mut buf).contents().to_vec();
        let after = check_after_cuts::<W>(contents, erased, &mut buf, &mut s);
        // The host retries: the update must complete.
        let f = life(
            SimFlash::<W>::from_bytes(after, erased, 2),
            erased,
            &new,
            &mut buf,
        );
        let fw = Firmware::start(f, platform(erased), &mut buf).unwrap();
        assert_eq!(
            booted_seq(&fw),
            Some(2),
            "retry after a cut at {k} did not complete"
        );
        k += stride;
    }
    (total, s)
}

/// Byte operations of a security counter raise: a sector erase and a record.
const COUNTER_RAISE_OPS: u64 = (crate::layout::ERASE_SIZE + crate::layout::COUNTER_LEN) as u64;

/// Random double and triple cuts: each life (boot, then the update if the new image is
/// not running) gets its own random cut point: a third of them anywhere, a third in the
/// 64 byte operations before the security counter's raise (the commit record, the test,
/// attempt and confirm flags), a third in the raise (the last byte operations of a life),
/// where uniform points would rarely fall. After the cuts, a reboot must boot the old or
/// the new image, and an uncut retry must complete the update.
pub(crate) fn multi_cuts<const W: usize>(erased: u8, runs: u32, cuts: u32, seed: u64) -> Survived {
    let new = image(Style::MN, 2);
    let initial = flashed::<W>(erased, &[image(Style::LM3, 1)]);
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let total = life(
        SimFlash::<W>::from_bytes(initial.clone(), erased, 1),
        erased,
        &new,
        &mut buf,
    )
    .ops();
    let mut rng = Rng::new(seed);
    let mut s = Survived::default();
    for run in 0..runs {
        let mut contents = initial.clone();
        for cut in 0..cuts {
            let mut f = SimFlash::<W>::from_bytes(contents, erased, u64::from(run * 7 + cut));
            let k = match rng.below(3) {
                0 => total.saturating_sub(COUNTER_RAISE_OPS + 1 + u64::from(rng.below(64))),
                1 => total.saturating_sub(1 + u64::from(rng.below(COUNTER_RAISE_OPS as u32))),
                _ => u64::from(rng.below(total as u32)),
            };
            f.set_power_budget(Some(k));
            contents = life(f, erased, &new, &mut buf).contents().to_vec();
        }
        let after = check_after_cuts::<W>(contents, erased, &mut buf, &mut s);
        let f = life(
            SimFlash::<W>::from_bytes(after, erased, 2),
            erased,
            &new,
            &mut buf,
        );
        let fw = Firmware::start(f, platform(erased), &mut buf).unwrap();
        assert_eq!(
            booted_seq(&fw),
            Some(2),
            "retry after {cuts} cuts did not complete"
        );
    }
    s
}

#[test]
fn power_cut_sweep_exhaustive_write_size_4_erased_ff() {
    let (total, s) = sweep::<4>(0xff, 1);
    std::println!(
        "power-cut sweep W=4 erased=0xff: {total} byte operations, {} cut points survived ({} old, {} new)",
        s.points,
        s.old,
        s.new
    );
    // README: `cargo test` alone runs this sweep of 14,156 points; those between the test
    // and attempt flags and those after the confirm flag (the security counter's raise)
    // boot the new image, every other the old one.
    assert_eq!(total, 14_156);
    assert_eq!((s.points, s.new), (total, 8 + COUNTER_RAISE_OPS));
}

#[test]
fn random_double_and_triple_power_cuts() {
    for cuts in [2, 3] {
        let s = multi_cuts::<4>(0xff, 40, cuts, 11);
        std::println!("{cuts} random cuts, 40 runs: {s:?}");
        assert_eq!(s.points, 40);
    }
    let s = multi_cuts::<1>(0x00, 20, 3, 12);
    assert_eq!(s.points, 20);
}

/// The full matrix: erased 0xFF and 0x00, write sizes 1, 4 and 8, every cut point, and
/// 500 random double and triple cuts each; one thread per erased value (the
/// configurations share nothing). `.ci/run` runs it with `cargo test --workspace --lib --
/// --ignored --nocapture power_cut_sweep_full_matrix`.
#[test]
#[ignore = "the full matrix (about a minute); run by .ci/run"]
fn power_cut_sweep_full_matrix() {
    /// One configuration; returns its cut points.
    fn one<const W: usize>(erased: u8) -> u64 {
        let (total, s) = sweep::<W>(erased, 1);
        let d = multi_cuts::<W>(erased, 500, 2, 21);
        let t = multi_cuts::<W>(erased, 500, 3, 22);
        std::println!(
            "W={W} erased={erased:#04x}: {total} cut points survived ({} old, {} new); \
             double cuts {}/500 ({} old, {} new); triple cuts {}/500 ({} old, {} new)",
            s.old,
            s.new,
            d.points,
            d.old,
            d.new,
            t.points,
            t.old,
            t.new
        );
        // README's "Power cuts": an update is 14,156 byte operations with write sizes 1
        // and 4, 14,160 with 8 (4,120 of them the security counter's raise); every cut
        // point survives, each booting the old or the new image: the new one after a cut
        // between the test flag and the attempt flag, and after every cut once the confirm
        // flag is written (the next boot raises the counter); every random double and
        // triple cut survives, each booting the old or the new image.
        assert_eq!(total, if W == 8 { 14_160 } else { 14_156 }, "W={W}");
        assert_eq!(s.points, total, "W={W}");
        assert_eq!(s.new, 8 + COUNTER_RAISE_OPS, "W={W}");
        // The seeded random cuts: 147 and 80 booted the old image, 353 and 420 the new.
        for (cuts, m, old) in [(2, d, 147), (3, t, 80)] {
            assert_eq!(
                (m.points, m.old, m.new),
                (500, old, 500 - old),
                "W={W} {cuts} cuts"
            );
        }
        total
    }
    let totals: u64 = std::thread::scope(|scope| {
        let runs: std::vec::Vec<_> = [0xff, 0x00]
            .into_iter()
            .map(|erased| {
                scope.spawn(move || one::<1>(erased) + one::<4>(erased) + one::<8>(erased))
            })
            .collect();
        runs.into_iter().map(|r| r.join().unwrap()).sum()
    });
    // "every cut point survived in each of the six configurations ...: 84,944 in all".
    assert_eq!(totals, 84_944);
}

mod file;
mod managed;
