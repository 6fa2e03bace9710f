//! Tests of the firmware logic on the simulated flash: the protocol, boot selection,
//! test -> confirm -> revert, and the power-cut sweeps.

use std::vec::Vec;

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::image::{
    EXAMPLE_SECRET_KEY, Header, ImageBuilder, ImageError, MAX_IMAGE_LEN, POLICY_IMAGE_LEN,
    SigningKey, example_public_key, sha256,
};
use hwirl_core::simulator::Rng;
use hwirl_core::style::Style;
use hwirl_core::table::PackedPolicy;
use hwirl_core::wire::{
    Boot, Command, NakReason, Refusal, Reply, Request, SCHEMA_HASH, Slot, SlotState, image_digest,
};

use crate::boot::Platform;
use crate::control::Pilot;
use crate::firmware::Firmware;
use crate::layout::FLASH_LEN;
use crate::serial::Clock;
use crate::sim::flash::SimFlash;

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

fn image(style: Style, sequence: u32) -> Vec<u8> {
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let mut buf = std::vec![0u8; POLICY_IMAGE_LEN];
    ImageBuilder::new(&PackedPolicy::from_policy(&style))
        .style(style.name())
        .sequence(sequence)
        .write_signed(&mut buf, &key)
        .unwrap();
    buf
}

/// Sends commands with increasing ids.
struct Host {
    id: u16,
    clock: FakeClock,
}

impl Host {
    fn new() -> Host {
        Host { id: 0, clock: FAST }
    }

    fn send<F: NorFlash>(
        &mut self,
        fw: &mut Firmware<F>,
        command: Command,
        buf: &mut [u8],
    ) -> Reply {
        self.id += 1;
        let r = fw.handle(
            &Request {
                id: self.id,
                command,
            },
            buf,
            &mut self.clock,
        );
        assert_eq!(r.id, self.id);
        r.reply
    }

    /// The whole update; the last reply (or the first refusal).
    fn update<F: NorFlash>(&mut self, fw: &mut Firmware<F>, img: &[u8], buf: &mut [u8]) -> Reply {
        let r = self.send(fw, Command::hello(), buf);
        if !matches!(r, Reply::Info(_)) {
            return r;
        }
        let begin = Command::Begin {
            len: img.len() as u32,
            digest: image_digest(img),
        };
        let Reply::Ack { next } = self.send(fw, begin, buf) else {
            return Reply::Refused(Refusal::Flash);
        };
        for (i, c) in img.chunks(512).enumerate().skip(next as usize / 512) {
            let data = heapless::Vec::from_slice(c).unwrap();
            let offset = (i * 512) as u32;
            match self.send(fw, Command::Chunk { offset, data }, buf) {
                Reply::Ack { .. } => {}
                other => return other,
            }
        }
        self.send(fw, Command::Finish, buf)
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
                Reply::Booted(Boot::Image {
                    confirmed: true,
                    ..
                })
            ),
            "{r:?}"
        );
    }
    fw.into_flash().contents().to_vec()
}

#[test]
fn an_empty_flash_boots_the_fallback_and_says_so() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let flash = SimFlash::<4>::in_memory(FLASH_LEN, 0xff, 1);
    let fw = Firmware::start(flash, platform(0xff), &mut buf).unwrap();
    assert_eq!(fw.booted().boot, Boot::Fallback);
    assert_eq!(fw.booted().slots, [SlotState::Empty; 2]);
    assert_eq!(fw.pilot(&buf), Pilot::Fallback);
    assert_eq!(fw.info().boot, Boot::Fallback);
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
        let Reply::Booted(Boot::Image {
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
    // A power cycle boots the same image without writing anything.
    let contents = fw.into_flash().contents().to_vec();
    let mut flash = SimFlash::<4>::from_bytes(contents, 0xff, 1);
    flash.set_power_budget(Some(0));
    // Boot of confirmed images only reads: a zero budget does not disturb it.
    let fw = Firmware::start(flash, platform(0xff), &mut buf).unwrap();
    assert_eq!(booted_seq(&fw), Some(5));
    assert_eq!(
        fw.booted().slots,
        [
            SlotState::Confirmed { sequence: 5 },
            SlotState::Confirmed { sequence: 2 }
        ]
    );
    match fw.pilot(&buf) {
        Pilot::Image(i) => assert_eq!(i.style_name(), "RN"),
        Pilot::Fallback => panic!("fallback"),
    }
}

#[test]
fn a_tampered_image_is_refused_and_never_booted() {
    let contents = flashed::<4>(0xff, &[image(Style::LM3, 1)]);
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = Firmware::start(
        SimFlash::<4>::from_bytes(contents, 0xff, 1),
        platform(0xff),
        &mut buf,
    )
    .unwrap();
    // One bit of the policy changed, the SHA256 TLV recomputed, the signature left alone.
    let mut bad = image(Style::MN, 2);
    bad[300] ^= 0x01;
    let hashed = Header::read(&bad).unwrap().hashed_len();
    let hash = sha256(&bad[..hashed]);
    // The SHA256 TLV's value follows the TLV info and its own entry header.
    bad[hashed + 8..hashed + 40].copy_from_slice(&hash);
    let r = Host::new().update(&mut fw, &bad, &mut buf);
    assert_eq!(r, Reply::Refused(Refusal::Image(ImageError::Signature)));
    assert_eq!(booted_seq(&fw), Some(1));
    fw.reboot(&mut buf).unwrap();
    assert_eq!(booted_seq(&fw), Some(1));
    assert_eq!(fw.booted().slots[1], SlotState::Incomplete);
}

#[test]
fn refusals_name_the_problem() {
    let contents = flashed::<4>(0xff, &[image(Style::LM3, 3)]);
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = Firmware::start(
        SimFlash::<4>::from_bytes(contents, 0xff, 1),
        platform(0xff),
        &mut buf,
    )
    .unwrap();
    let mut host = Host::new();
    assert_eq!(
        host.send(&mut fw, Command::Finish, &mut buf),
        Reply::Refused(Refusal::NoHello)
    );
    let r = host.send(
        &mut fw,
        Command::Hello {
            version: 9,
            schema: SCHEMA_HASH,
        },
        &mut buf,
    );
    assert_eq!(r, Reply::Refused(Refusal::Version { firmware: 1 }));
    let r = host.send(
        &mut fw,
        Command::Hello {
            version: 1,
            schema: 1,
        },
        &mut buf,
    );
    assert_eq!(
        r,
        Reply::Refused(Refusal::Schema {
            firmware: SCHEMA_HASH
        })
    );
    // A stale sequence number.
    let r = host.update(&mut fw, &image(Style::MN, 3), &mut buf);
    assert_eq!(r, Reply::Refused(Refusal::Stale { booted: 3 }));
    // Bytes that are not the announced digest.
    let img = image(Style::MN, 4);
    host.send(&mut fw, Command::hello(), &mut buf);
    let begin = Command::Begin {
        len: img.len() as u32,
        digest: [0; 32],
    };
    assert_eq!(host.send(&mut fw, begin, &mut buf), Reply::Ack { next: 0 });
    for (i, c) in img.chunks(512).enumerate() {
        let data = heapless::Vec::from_slice(c).unwrap();
        host.send(
            &mut fw,
            Command::Chunk {
                offset: (i * 512) as u32,
                data,
            },
            &mut buf,
        );
    }
    assert_eq!(
        host.send(&mut fw, Command::Finish, &mut buf),
        Reply::Refused(Refusal::Digest)
    );
    let chunk = Command::Chunk {
        offset: 0,
        data: heapless::Vec::new(),
    };
    assert_eq!(
        host.send(&mut fw, chunk, &mut buf),
        Reply::Refused(Refusal::NoSession)
    );
    let too_long = Command::Begin {
        len: 10_000_000,
        digest: [0; 32],
    };
    assert!(matches!(
        host.send(&mut fw, too_long, &mut buf),
        Reply::Refused(Refusal::TooLong { .. })
    ));
    assert_eq!(booted_seq(&fw), Some(3));
}

#[test]
fn chunks_are_idempotent_and_a_session_resumes_after_a_reconnect() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = Firmware::start(
        SimFlash::<8>::in_memory(FLASH_LEN, 0x00, 1),
        platform(0x00),
        &mut buf,
    )
    .unwrap();
    let img = image(Style::LM2, 1);
    let mut host = Host::new();
    host.send(&mut fw, Command::hello(), &mut buf);
    let begin = Command::Begin {
        len: img.len() as u32,
        digest: image_digest(&img),
    };
    assert_eq!(
        host.send(&mut fw, begin.clone(), &mut buf),
        Reply::Ack { next: 0 }
    );
    let chunk = |offset: usize, len: usize| Command::Chunk {
        offset: offset as u32,
        data: heapless::Vec::from_slice(&img[offset..offset + len]).unwrap(),
    };
    assert_eq!(
        host.send(&mut fw, chunk(0, 512), &mut buf),
        Reply::Ack { next: 512 }
    );
    // The same chunk again: acknowledged, not written twice.
    assert_eq!(
        host.send(&mut fw, chunk(0, 512), &mut buf),
        Reply::Ack { next: 512 }
    );
    // A gap: NAKed with the offset expected.
    let r = host.send(&mut fw, chunk(1024, 512), &mut buf);
    assert_eq!(
        r,
        Reply::Nak {
            reason: NakReason::OutOfOrder,
            next: 512
        }
    );
    // A chunk that is not whole words and does not end the image.
    let r = host.send(&mut fw, chunk(512, 13), &mut buf);
    assert_eq!(
        r,
        Reply::Nak {
            reason: NakReason::Misaligned,
            next: 512
        }
    );
    // An overlapping chunk writes only the new part.
    assert_eq!(
        host.send(&mut fw, chunk(256, 512), &mut buf),
        Reply::Ack { next: 768 }
    );
    // The link breaks; a new connection says hello and resumes with the same Begin.
    fw.link_reset();
    assert_eq!(
        host.send(&mut fw, Command::Status, &mut buf),
        Reply::Refused(Refusal::NoHello)
    );
    host.send(&mut fw, Command::hello(), &mut buf);
    assert_eq!(
        host.send(&mut fw, begin, &mut buf),
        Reply::Ack { next: 768 }
    );
    assert_eq!(
        host.send(&mut fw, chunk(768, 512), &mut buf),
        Reply::Ack { next: 1280 }
    );
    let last = img.len() - 1280;
    assert_eq!(
        host.send(&mut fw, chunk(1280, last), &mut buf),
        Reply::Ack {
            next: img.len() as u32
        }
    );
    let r = host.send(&mut fw, Command::Finish, &mut buf);
    assert!(
        matches!(
            r,
            Reply::Booted(Boot::Image {
                sequence: 1,
                confirmed: true,
                ..
            })
        ),
        "{r:?}"
    );
    // A retransmitted Finish is answered with what runs.
    assert_eq!(host.send(&mut fw, Command::Finish, &mut buf), r);
}

#[test]
fn an_image_that_fails_its_self_test_is_reverted() {
    let contents = flashed::<4>(0xff, &[image(Style::LM3, 1)]);
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = Firmware::start(
        SimFlash::<4>::from_bytes(contents, 0xff, 1),
        platform(0xff),
        &mut buf,
    )
    .unwrap();
    // A clock on which every control step takes 0.2 s: the self-test overruns.
    let mut host = Host {
        id: 0,
        clock: FakeClock {
            now: 0,
            step_us: 200_000,
        },
    };
    let r = host.update(&mut fw, &image(Style::MN, 2), &mut buf);
    assert_eq!(r, Reply::Refused(Refusal::SelfTest));
    assert_eq!(booted_seq(&fw), Some(1));
    assert_eq!(fw.booted().slots[1], SlotState::Attempted { sequence: 2 });
    // And it stays reverted over a power cycle.
    fw.reboot(&mut buf).unwrap();
    assert_eq!(booted_seq(&fw), Some(1));
    // A later update replaces it.
    let r = Host::new().update(&mut fw, &image(Style::MN, 3), &mut buf);
    assert!(
        matches!(
            r,
            Reply::Booted(Boot::Image {
                sequence: 3,
                slot: Slot::B,
                ..
            })
        ),
        "{r:?}"
    );
}

#[test]
fn a_damaged_slot_is_never_used() {
    let mut contents = flashed::<4>(0xff, &[image(Style::LM3, 1), image(Style::MN, 2)]);
    // Flip one bit inside slot B's image (a policy byte).
    let b = crate::layout::slot_start(Slot::B) as usize;
    contents[b + 500] ^= 0x40;
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let fw = Firmware::start(
        SimFlash::<4>::from_bytes(contents.clone(), 0xff, 1),
        platform(0xff),
        &mut buf,
    )
    .unwrap();
    assert_eq!(booted_seq(&fw), Some(1));
    assert_eq!(
        fw.booted().slots[1],
        SlotState::Invalid {
            error: ImageError::Hash
        }
    );
    // Both damaged: the fallback.
    let a = crate::layout::slot_start(Slot::A) as usize;
    contents[a + 20] ^= 0x01;
    let fw = Firmware::start(
        SimFlash::<4>::from_bytes(contents, 0xff, 1),
        platform(0xff),
        &mut buf,
    )
    .unwrap();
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

/// Found while writing the `frame_decode` fuzz target (its recorded `stale-update` seed
/// reproduces it: the booted image in the buffer fails its check): Finish reads the
/// received image into the image buffer to validate it, over the running image, and a
/// refused update left it there, so the control loop would have driven with the refused
/// (here: stale, but validly signed) image while reporting the running one.
#[test]
fn a_refused_update_leaves_the_running_image_in_the_buffer() {
    let contents = flashed::<4>(0xff, &[image(Style::LM3, 1), image(Style::MN, 2)]);
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = Firmware::start(
        SimFlash::<4>::from_bytes(contents, 0xff, 1),
        platform(0xff),
        &mut buf,
    )
    .unwrap();
    let mut tampered = image(Style::RN, 3);
    tampered[400] ^= 0x02;
    for (img, refusal) in [
        (image(Style::LM3, 1), Refusal::Stale { booted: 2 }),
        (tampered, Refusal::Image(ImageError::Hash)),
    ] {
        let r = Host::new().update(&mut fw, &img, &mut buf);
        assert_eq!(r, Reply::Refused(refusal));
        match fw.pilot(&buf) {
            Pilot::Image(i) => assert_eq!((i.sequence(), i.style_name()), (2, "MN")),
            Pilot::Fallback => panic!("the running image is gone from the buffer"),
        }
    }
}

/// Found while writing the `flash_session` fuzz target (its seed
/// `pending-then-update-before-self-test` reproduces it: "nothing booted although the old
/// image existed"): a power cut right after an update's commit record leaves the new image
/// pending; the next boot runs it in its test state, and `hwirl-fw serve` takes commands
/// before any self-test. An update begun then erased the other slot, the confirmed image
/// the test would revert to, so a second cut left nothing bootable.
#[test]
fn an_update_begun_during_a_test_boot_settles_the_test_first() {
    let old = flashed::<4>(0xff, &[image(Style::LM3, 1)]);
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    // Cut the update of sequence 2 right after its commit record (10,012 byte operations).
    let mut fw = Firmware::start(
        SimFlash::<4>::from_bytes(old, 0xff, 1),
        platform(0xff),
        &mut buf,
    )
    .unwrap();
    fw.flash_mut().set_power_budget(Some(10_012));
    Host::new().update(&mut fw, &image(Style::MN, 2), &mut buf);
    let mut flash = fw.into_flash();
    assert!(flash.is_off());
    flash.power_on();
    let mut fw = Firmware::start(flash, platform(0xff), &mut buf).unwrap();
    assert!(matches!(
        fw.booted().boot,
        Boot::Image {
            sequence: 2,
            confirmed: false,
            ..
        }
    ));
    // No self-test yet: an update begins, and the power fails while it erases slot A.
    let mut host = Host::new();
    host.send(&mut fw, Command::hello(), &mut buf);
    fw.flash_mut().set_power_budget(Some(6_000));
    let img = image(Style::RN, 3);
    let begin = Command::Begin {
        len: img.len() as u32,
        digest: image_digest(&img),
    };
    host.send(&mut fw, begin, &mut buf);
    let mut flash = fw.into_flash();
    assert!(flash.is_off());
    flash.power_on();
    let fw = Firmware::start(flash, platform(0xff), &mut buf).unwrap();
    // Begin confirmed the running image before erasing the other slot.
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

/// Random double and triple cuts: each life (boot, then the update if the new image is
/// not running) gets its own random cut point: half of them anywhere, half in the last 64
/// byte operations of a life (the commit record, the attempt and confirm flags), where
/// uniform points would rarely fall. After the cuts, a reboot must boot the old or the
/// new image, and an uncut retry must complete the update.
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
            let k = if rng.below(2) == 0 {
                total.saturating_sub(1 + u64::from(rng.below(64)))
            } else {
                u64::from(rng.below(total as u32))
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
    assert_eq!(s.points, total);
    assert!(s.old > 0 && s.new > 0);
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
    fn one<const W: usize>(erased: u8) {
        let (total, s) = sweep::<W>(erased, 1);
        assert_eq!(s.points, total);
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
    }
    std::thread::scope(|scope| {
        for erased in [0xff, 0x00] {
            scope.spawn(move || {
                one::<1>(erased);
                one::<4>(erased);
                one::<8>(erased);
            });
        }
    });
}
