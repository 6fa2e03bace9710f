//! The firmware's fuzz targets: what a vehicle reads from outside is a byte stream on its
//! serial port and whatever its flash holds after a power cut or damage.
//!
//! * [`frame_decode`]: arbitrary bytes -> the frame decoder (as requests and as responses)
//!   and the firmware's serial endpoint, fed in fuzzer-chosen chunk sizes.
//! * [`boot_from_flash`]: arbitrary flash contents -> boot selection, checked against an
//!   independent reading of the flash.
//! * [`flash_session`]: a fuzzer-chosen sequence of protocol messages (a real image's
//!   Begin, Chunks and Finish mixed with arbitrary ones, resets, self-tests) and a
//!   fuzzer-chosen power-cut point; after the reboot the firmware boots the old or the new
//!   image, never an invalid one, never nothing when an old valid image existed.
//!
//! The flash states the targets start from are made by real updates through
//! [`Firmware::handle`] (built once, on first use), so every input costs a copy of the
//! flash and the firmware work it asks for, nothing more. Each input is read with
//! [`Bytes`], which reads zeros past the end: every byte string is a valid input.
//!
//! This file holds what the targets share (input reading, flash models and templates,
//! the workstation's side of an update); each target is a file of its own, named after
//! it: `frame_decode.rs`, `boot_from_flash.rs`, `flash_session.rs`. Their public items are
//! re-exported here.

use std::fmt::Debug;
use std::ops::Range;
use std::sync::OnceLock;

use hwirl_core::image::{
    EXAMPLE_SECRET_KEY, Header, ImageBuilder, MAX_IMAGE_LEN, POLICY_IMAGE_LEN, SigningKey,
    ValidImage, crc32, example_public_key, sha256,
};
use hwirl_core::style::Style;
use hwirl_core::table::PackedPolicy;
use hwirl_core::wire::{
    Boot, CHUNK_LEN, Command, FrameDecoder, FrameError, MAX_FRAME_LEN, NakReason, Refusal, Reply,
    Request, Response, Slot, SlotState, UNKNOWN_ID, encode_frame, image_digest,
};
use hwirl_fw::boot::{self, BootOutcome, Platform};
use hwirl_fw::firmware::Firmware;
use hwirl_fw::layout::{
    ATTEMPT_AT, ATTEMPT_MAGIC, COMMIT_AT, COMMIT_LEN, CONFIRM_AT, CONFIRM_MAGIC, Commit,
    CommitField, FLAG_LEN, FLASH_LEN, SLOT_LEN, record_sector, slot_start,
};
use hwirl_fw::serial::{Clock, Serial, SerialError};
use hwirl_fw::sim::flash::SimFlash;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Reads an input front to back; past the end every read is zero, so no input is
/// "too short".
#[derive(Debug)]
pub struct Bytes<'a> {
    data: &'a [u8],
}

impl<'a> Bytes<'a> {
    /// Read `data`.
    pub fn new(data: &'a [u8]) -> Bytes<'a> {
        Bytes { data }
    }

    /// Whether every byte was read.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The next byte (0 past the end).
    pub fn u8(&mut self) -> u8 {
        let (&b, rest) = self.data.split_first().unwrap_or((&0, &[]));
        self.data = rest;
        b
    }

    /// The next `N` bytes (zeros past the end).
    pub fn array<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        for o in &mut out {
            *o = self.u8();
        }
        out
    }

    /// A little-endian u16.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.array())
    }

    /// A little-endian u32.
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.array())
    }

    /// A little-endian u64.
    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.array())
    }

    /// Up to `n` bytes.
    pub fn take(&mut self, n: usize) -> &'a [u8] {
        let (head, rest) = self.data.split_at(n.min(self.data.len()));
        self.data = rest;
        head
    }

    /// Everything not read yet.
    pub fn rest(&mut self) -> &'a [u8] {
        std::mem::take(&mut self.data)
    }
}

/// The flash model of an input: write size and erased value (3 bits of a config byte).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Model {
    /// 1, 4 or 8.
    pub write_size: usize,
    /// 0xFF or 0x00.
    pub erased: u8,
}

impl Model {
    /// Bits 0-1: write size (1, 4, 8, 4); bit 2: erased value 0x00 (else 0xFF).
    pub fn from_bits(bits: u8) -> Model {
        Model {
            write_size: [1, 4, 8, 4][usize::from(bits & 3)],
            erased: if bits & 4 == 0 { 0xff } else { 0x00 },
        }
    }

    /// The bits [`Model::from_bits`] reads.
    pub fn bits(self) -> u8 {
        let w = match self.write_size {
            1 => 0,
            8 => 2,
            _ => 1,
        };
        w | if self.erased == 0 { 4 } else { 0 }
    }

    fn index(self) -> usize {
        usize::from(self.bits() & 3) + if self.erased == 0 { 3 } else { 0 }
    }

    /// Every model: write sizes 1, 4, 8, erased 0xFF and 0x00.
    pub const ALL: [Model; 6] = [
        Model {
            write_size: 1,
            erased: 0xff,
        },
        Model {
            write_size: 4,
            erased: 0xff,
        },
        Model {
            write_size: 8,
            erased: 0xff,
        },
        Model {
            write_size: 1,
            erased: 0x00,
        },
        Model {
            write_size: 4,
            erased: 0x00,
        },
        Model {
            write_size: 8,
            erased: 0x00,
        },
    ];
}

/// Call `$f::<W>(args)` with the model's write size as the const parameter.
macro_rules! with_write_size {
    ($w:expr, $f:ident ( $($arg:expr),* )) => {
        match $w {
            1 => $f::<1>($($arg),*),
            8 => $f::<8>($($arg),*),
            _ => $f::<4>($($arg),*),
        }
    };
}

/// What the flash holds before the input acts on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Base {
    /// Erased.
    Erased,
    /// The old image (sequence 1) in slot A, confirmed.
    Old,
    /// The old image in A and the new one (sequence 2) in B, both confirmed.
    OldAndNew,
}

/// The platform of the targets: the RFC 8032 development key (what signs the images
/// below) and the model's erased value.
pub fn platform(erased: u8) -> Platform {
    Platform {
        key: example_public_key(),
        erased,
    }
}

fn signed(style: Style, sequence: u32) -> Vec<u8> {
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let mut buf = vec![0u8; POLICY_IMAGE_LEN];
    ImageBuilder::new(&PackedPolicy::from_policy(&style))
        .style(style.name())
        .sequence(sequence)
        .write_signed(&mut buf, &key)
        .expect("a policy-only image fits its buffer");
    buf
}

/// The old image: LM3's rule policy, sequence 1.
pub fn old_image() -> &'static [u8] {
    static IMAGE: OnceLock<Vec<u8>> = OnceLock::new();
    IMAGE.get_or_init(|| signed(Style::LM3, 1))
}

/// The new image: MN's rule policy, sequence 2.
pub fn new_image() -> &'static [u8] {
    static IMAGE: OnceLock<Vec<u8>> = OnceLock::new();
    IMAGE.get_or_init(|| signed(Style::MN, 2))
}

/// The sequence and style of `bytes` if they are [`old_image`] or [`new_image`] (both
/// checked with [`ValidImage::validate`] the first time).
fn known_image(bytes: &[u8]) -> Option<(u64, &'static str)> {
    static KNOWN: OnceLock<[(u64, &'static str); 2]> = OnceLock::new();
    let known = KNOWN.get_or_init(|| {
        [old_image(), new_image()].map(|image| {
            let v = ValidImage::validate(image, &example_public_key()).expect("a valid image");
            (v.sequence(), v.style_name())
        })
    });
    if bytes == old_image() {
        Some(known[0])
    } else if bytes == new_image() {
        Some(known[1])
    } else {
        None
    }
}

/// The flash contents of `base` for `model`, made by real updates (built once).
pub fn template(model: Model, base: Base) -> &'static [u8] {
    static ERASED: [OnceLock<Vec<u8>>; 2] = [const { OnceLock::new() }; 2];
    static FLASHED: [OnceLock<Vec<u8>>; 12] = [const { OnceLock::new() }; 12];
    match base {
        Base::Erased => {
            ERASED[usize::from(model.erased == 0)].get_or_init(|| vec![model.erased; FLASH_LEN])
        }
        Base::Old | Base::OldAndNew => {
            let both = base == Base::OldAndNew;
            FLASHED[2 * model.index() + usize::from(both)].get_or_init(|| {
                let images: &[&[u8]] = if both {
                    &[old_image(), new_image()]
                } else {
                    &[old_image()]
                };
                with_write_size!(model.write_size, flashed(model.erased, images))
            })
        }
    }
}

fn flashed<const W: usize>(erased: u8, images: &[&[u8]]) -> Vec<u8> {
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let flash = SimFlash::<W>::in_memory(FLASH_LEN, erased, 1);
    let mut fw = Firmware::start(flash, platform(erased), &mut buf).expect("boot");
    let mut host = Host::default();
    for image in images {
        let r = host.update(&mut fw, image, &mut buf);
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

/// A clock on which every reading is 10 us later: self-tests always pass.
#[derive(Debug, Default)]
pub struct StepClock(u64);

impl Clock for StepClock {
    fn now_us(&mut self) -> u64 {
        self.0 = self.0.saturating_add(10);
        self.0
    }
}

/// The workstation's side of an update, as `hwirl flash` does it, through
/// [`Firmware::handle`].
#[derive(Debug, Default)]
pub struct Host {
    id: u16,
    clock: StepClock,
}

impl Host {
    /// Send one command; the response must carry its id.
    pub fn send<const W: usize>(
        &mut self,
        fw: &mut Firmware<SimFlash<W>>,
        command: Command,
        buf: &mut [u8],
    ) -> Reply {
        self.id = self.id.wrapping_add(1) % UNKNOWN_ID;
        let r = fw.handle(
            &Request {
                id: self.id,
                command,
            },
            buf,
            &mut self.clock,
        );
        assert_eq!(r.id, self.id, "a response to another request");
        r.reply
    }

    /// The whole update of `image`: hello, begin, chunks from where the firmware says,
    /// finish. Returns the last reply, or the first that ends the update.
    pub fn update<const W: usize>(
        &mut self,
        fw: &mut Firmware<SimFlash<W>>,
        image: &[u8],
        buf: &mut [u8],
    ) -> Reply {
        let r = self.send(fw, Command::hello(), buf);
        if !matches!(r, Reply::Info(_)) {
            return r;
        }
        let begin = Command::Begin {
            len: image.len() as u32,
            digest: image_digest(image),
        };
        let mut next = match self.send(fw, begin, buf) {
            Reply::Ack { next } => next as usize,
            other => return other,
        };
        while next < image.len() {
            let r = self.send(fw, chunk(image, next, CHUNK_LEN), buf);
            match r {
                Reply::Ack { next: n } if n as usize > next => next = n as usize,
                other => return other,
            }
        }
        self.send(fw, Command::Finish, buf)
    }
}

/// A chunk of `image`: up to `len` bytes at `offset` (clamped to the image).
fn chunk(image: &[u8], offset: usize, len: usize) -> Command {
    let start = offset.min(image.len());
    let end = start.saturating_add(len.min(CHUNK_LEN)).min(image.len());
    Command::Chunk {
        offset: start as u32,
        data: heapless::Vec::from_slice(&image[start..end]).expect("at most CHUNK_LEN bytes"),
    }
}

/// The booted image must be in `buf`, validate with the firmware's key, and be the one
/// reported; returns its bytes (empty for the fallback).
fn booted_image<'b, const W: usize>(fw: &Firmware<SimFlash<W>>, buf: &'b [u8]) -> &'b [u8] {
    let o = fw.booted();
    match &o.boot {
        Boot::Fallback => {
            assert_eq!(o.image_len, 0);
            &[]
        }
        Boot::Image {
            sequence, style, ..
        } => {
            let bytes = &buf[..o.image_len];
            // The two images of the targets were validated once; anything else is
            // validated here.
            let (seq, name) = match known_image(bytes) {
                Some(known) => known,
                None => {
                    let image = ValidImage::validate(bytes, &fw.platform().key)
                        .unwrap_or_else(|e| panic!("the booted image in the buffer fails: {e}"));
                    (image.sequence(), image.style_name())
                }
            };
            assert_eq!(seq, *sequence, "booted: {:?}", o.boot);
            assert_eq!(name, style.as_str());
            bytes
        }
    }
}

// After `with_write_size!`, so the targets can use it.
mod boot_from_flash;
mod flash_session;
mod frame_decode;

pub use boot_from_flash::{
    RECORD_WINDOW, REPAIR_IMAGES, RESEAL_RECORDS, SLOT_WINDOW, boot_from_flash, boot_input,
    boot_window, window_of,
};
pub use flash_session::{
    CUT_RANGE, Op, SessionRun, Which, flash_session, session_input, session_run,
};
pub use frame_decode::{FrameRun, frame_decode, frame_input, frame_run};
