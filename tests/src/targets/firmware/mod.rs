//! The firmware's fuzz targets: what a vehicle reads from outside is a byte stream on its
//! serial port and whatever its flash holds after a power cut or damage.
//!
//! * [`frame_decode`]: arbitrary bytes -> SMP serial frames, SMP packets (as requests and
//!   as responses), the firmware's serial endpoint (fed in fuzzer-chosen chunk sizes) and
//!   its UDP answer to the bytes as one datagram.
//! * [`smp_packet`]: arbitrary bytes as one UDP datagram -> the CBOR request and response
//!   decoders and the firmware's answer.
//! * [`boot_from_flash`]: arbitrary flash contents -> boot selection, checked against an
//!   independent reading of the flash.
//! * [`flash_session`]: a fuzzer-chosen sequence of SMP requests (a real image's upload
//!   chunks mixed with arbitrary ones, state writes, other clients, resets, self-tests) and a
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

use std::ops::Range;
use std::sync::OnceLock;

use hwirl_core::image::{
    EXAMPLE_SECRET_KEY, Header as ImageHeader, ImageBuilder, MAX_IMAGE_LEN, POLICY_IMAGE_LEN,
    SigningKey, ValidImage, crc32, example_public_key, sha256,
};
use hwirl_core::style::Style;
use hwirl_core::table::PackedPolicy;
use hwirl_core::wire::serial::{FrameError, SerialDecoder, encode_frame};
use hwirl_core::wire::smp::{BUF_SIZE, HEADER_LEN, Header, Request, Response, Upload};
use hwirl_core::wire::{Boot, Digest, Slot, SlotState, image_digest};
use hwirl_fw::boot::{self, BootOutcome, Platform};
use hwirl_fw::firmware::{Firmware, SerialEndpoint};
use hwirl_fw::layout::{
    ATTEMPT_AT, ATTEMPT_MAGIC, COMMIT_AT, COMMIT_LEN, CONFIRM_AT, CONFIRM_MAGIC, COUNTER_LEN,
    Commit, CommitField, CounterRecord, FLAG_LEN, FLASH_LEN, SLOT_LEN, TEST_AT, counter_sector,
    record_sector, slot_start,
};
use hwirl_fw::serial::{Clock, Serial, SerialError};
use hwirl_fw::sim::flash::SimFlash;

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
        assert_eq!(r, Got::Ok);
        assert!(
            matches!(
                fw.booted().boot,
                Boot::Image {
                    confirmed: true,
                    ..
                }
            ),
            "{:?}",
            fw.booted().boot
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

/// An SMP answer, owned.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Got {
    /// Upload progress: the next offset.
    Off(u32),
    /// An error: its code.
    Err(u16),
    /// Any other success.
    Ok,
}

/// Chunk bytes per upload request (what fits a UDP datagram with room to spare).
pub const CHUNK: usize = 1024;

/// The workstation's side of an update, as `hwirl flash` does it, through
/// [`Firmware::handle`], as client `client`.
#[derive(Debug, Default)]
pub struct Host {
    seq: u8,
    /// The client id the requests come from.
    pub client: u64,
    clock: StepClock,
    /// Every request packet sent and the answer packet it got, in order.
    pub record: Vec<(Vec<u8>, Vec<u8>)>,
}

impl Host {
    /// Send one request; the answer must decode and carry its sequence number. A reset
    /// it asks for is done (a flash error there is a power cut, seen by the caller).
    pub fn send<const W: usize>(
        &mut self,
        fw: &mut Firmware<SimFlash<W>>,
        request: Request<'_>,
        buf: &mut [u8],
    ) -> Got {
        self.seq = self.seq.wrapping_add(1);
        let mut packet = vec![0u8; BUF_SIZE];
        let n = request
            .encode(self.seq, &mut packet)
            .expect("a request fits");
        let mut out = vec![0u8; BUF_SIZE];
        let a = fw.handle(&packet[..n], self.client, &mut out, buf, &mut self.clock);
        self.record
            .push((packet[..n].to_vec(), out[..a.len].to_vec()));
        let (h, response) = Response::decode(&out[..a.len]).expect("the answer decodes");
        assert_eq!(h.seq, self.seq, "an answer to another request");
        if a.reset {
            let _ = fw.reset(buf, &mut self.clock);
        }
        match response {
            Response::Upload { off, .. } => Got::Off(off),
            Response::Error { rc, .. } => Got::Err(rc),
            _ => Got::Ok,
        }
    }

    /// The whole update of `image`: the upload from where the firmware says, then a
    /// reset. Returns the last answer, or the first that ends the update.
    pub fn update<const W: usize>(
        &mut self,
        fw: &mut Firmware<SimFlash<W>>,
        image: &[u8],
        buf: &mut [u8],
    ) -> Got {
        let mut off = 0usize;
        let sha = image_digest(image);
        loop {
            let r = self.send(fw, upload(image, off, CHUNK, Some(sha)), buf);
            match r {
                Got::Off(n) if n as usize == image.len() => break,
                Got::Off(n) if n as usize > off => off = n as usize,
                other => return other,
            }
        }
        self.send(fw, Request::Reset, buf)
    }
}

/// An upload request of up to `len` bytes of `image` at `offset` (clamped to the
/// image); at offset 0 with the length and `sha`.
pub fn upload(image: &[u8], offset: usize, len: usize, sha: Option<Digest>) -> Request<'_> {
    let start = offset.min(image.len());
    let end = start.saturating_add(len.min(CHUNK)).min(image.len());
    let first = start == 0;
    Request::Upload(Upload {
        image: 0,
        off: start as u32,
        data: &image[start..end],
        len: first.then_some(image.len() as u32),
        sha: if first { sha } else { None },
        upgrade: false,
    })
}

/// A packet that decodes as a request (or as a response) re-encodes to a packet that
/// decodes to the same message.
fn reencodes(packet: &[u8]) {
    let mut out = vec![0u8; BUF_SIZE];
    if let Ok((h, r)) = Request::decode(packet) {
        let n = r
            .encode(h.seq, &mut out)
            .expect("a decoded request re-encodes");
        assert_eq!(Request::decode(&out[..n]).expect("re-decodes").1, r);
    }
    if let Ok((h, r)) = Response::decode(packet) {
        let n = r
            .encode(&h, &mut out)
            .expect("a decoded response re-encodes");
        assert_eq!(Response::decode(&out[..n]).expect("re-decodes").1, r);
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
mod smp_packet;

pub use boot_from_flash::{
    RECORD_WINDOW, REPAIR_IMAGES, RESEAL_RECORDS, SLOT_WINDOW, boot_from_flash, boot_input,
    boot_window, window_of,
};
pub use flash_session::{
    CUT_RANGE, Op, SessionRun, Which, flash_session, session_input, session_run,
};
pub use frame_decode::{FrameRun, frame_decode, frame_input, frame_run};
pub use smp_packet::smp_packet;
