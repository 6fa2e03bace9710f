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

use std::fmt::Debug;
use std::ops::Range;
use std::sync::OnceLock;

use hwirl_core::image::{
    EXAMPLE_SECRET_KEY, ImageBuilder, MAX_IMAGE_LEN, POLICY_IMAGE_LEN, SigningKey, TRAILER_LEN,
    ValidImage, crc32, example_public_key,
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

fn signed(style: Style, sequence: u64) -> Vec<u8> {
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

// ---------------------------------------------------------------------------------------
// frame_decode

/// A serial port that delivers `input` in chunks of the given sizes (a size of 0 is a
/// poll on which nothing arrived) and records what the firmware sends.
#[derive(Debug)]
struct ChunkedSerial<'a> {
    input: &'a [u8],
    sizes: &'a [usize],
    turn: usize,
    output: Vec<u8>,
}

impl Serial for ChunkedSerial<'_> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, SerialError> {
        let size = self.sizes[self.turn % self.sizes.len()];
        self.turn = self.turn.wrapping_add(1);
        let n = size.min(buf.len()).min(self.input.len());
        let (head, rest) = self.input.split_at(n);
        buf[..n].copy_from_slice(head);
        self.input = rest;
        Ok(n)
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), SerialError> {
        self.output.extend_from_slice(bytes);
        Ok(())
    }
}

/// What [`frame_decode`] saw: for tests that check a seed still means what it meant.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameRun {
    /// Frames in the stream decoded as requests (valid or not).
    pub frames: usize,
    /// Of those, valid requests.
    pub requests: usize,
    /// Frames in the stream that decode as responses.
    pub responses: usize,
    /// What the firmware runs at the end.
    pub booted: Boot,
}

/// The layout of a [`frame_decode`] input.
///
/// Byte 0: bits 0-2: number of chunk sizes minus one; bits 3-5: the flash model
/// ([`Model::from_bits`]); bits 6-7: the flash the firmware boots from (0 erased, 1 the old
/// image, 2-3 the old and the new image). Then the chunk sizes, one byte each (0: a poll
/// on which nothing arrives), used in turn; then the byte stream.
pub fn frame_input(model: Model, base: Base, sizes: &[u8], stream: &[u8]) -> Vec<u8> {
    assert!((1..=8).contains(&sizes.len()));
    let base = match base {
        Base::Erased => 0,
        Base::Old => 1,
        Base::OldAndNew => 2,
    };
    let mut out = vec![(sizes.len() - 1) as u8 | model.bits() << 3 | base << 6];
    out.extend_from_slice(sizes);
    out.extend_from_slice(stream);
    out
}

/// Arbitrary bytes -> the frame decoder and the firmware's serial endpoint, in
/// fuzzer-chosen chunk sizes (layout: [`frame_input`]). Never a panic or a hang, and:
///
/// * every frame that decodes (as a request or a response) re-encodes to a valid frame
///   (delimiters at both ends, no zero inside, at most [`MAX_FRAME_LEN`] bytes) that
///   decodes to the same message; there are never more frames than delimiters;
/// * the firmware answers every frame exactly once, in order, with a frame that decodes:
///   the request's id, or [`UNKNOWN_ID`] and a [`NakReason::BadFrame`] NAK for a bad one;
/// * after every read, the update session's next expected offset never exceeds the
///   announced length, the length never exceeds a slot, and the offset is a whole number
///   of flash words (or the end); no Ack or Nak names an offset beyond the longest
///   length announced;
/// * what the firmware runs at the end is in its image buffer and validates.
pub fn frame_decode(data: &[u8]) {
    frame_run(data);
}

/// [`frame_decode`], returning what it saw.
pub fn frame_run(data: &[u8]) -> FrameRun {
    let mut input = Bytes::new(data);
    let config = input.u8();
    let mut sizes: Vec<usize> = (0..=(config & 7))
        .map(|_| usize::from(input.u8()))
        .collect();
    if sizes.iter().all(|&s| s == 0) {
        sizes[0] = 1;
    }
    let model = Model::from_bits(config >> 3);
    let base = match config >> 6 {
        0 => Base::Erased,
        1 => Base::Old,
        _ => Base::OldAndNew,
    };
    let stream = input.rest();
    let requests = decode_stream::<Request>(stream);
    let responses = decode_stream::<Response>(stream);
    let booted = with_write_size!(
        model.write_size,
        serve_stream(model, base, &sizes, stream, &requests)
    );
    FrameRun {
        frames: requests.len(),
        requests: requests.iter().filter(|r| r.is_ok()).count(),
        responses: responses.iter().filter(|r| r.is_ok()).count(),
        booted,
    }
}

fn decode_stream<T>(stream: &[u8]) -> Vec<Result<T, FrameError>>
where
    T: Serialize + DeserializeOwned + PartialEq + Debug,
{
    let mut decoder = FrameDecoder::new();
    let results: Vec<Result<T, FrameError>> =
        stream.iter().filter_map(|&b| decoder.push(b)).collect();
    let delimiters = stream.iter().filter(|&&b| b == 0).count();
    assert!(results.len() <= delimiters);
    for message in results.iter().flatten() {
        let mut frame = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(message, &mut frame)
            .unwrap_or_else(|e| panic!("a decoded {message:?} does not re-encode: {e}"));
        let frame = &frame[..n];
        assert!(n >= 3, "{frame:?}");
        assert_eq!((frame[0], frame[n - 1]), (0, 0));
        assert!(frame[1..n - 1].iter().all(|&b| b != 0), "{frame:?}");
        let mut d = FrameDecoder::new();
        let back: Vec<Result<T, FrameError>> = frame.iter().filter_map(|&b| d.push(b)).collect();
        assert!(
            matches!(back.as_slice(), [Ok(m)] if m == message),
            "{message:?} re-decodes as {back:?}"
        );
    }
    results
}

fn serve_stream<const W: usize>(
    model: Model,
    base: Base,
    sizes: &[usize],
    stream: &[u8],
    requests: &[Result<Request, FrameError>],
) -> Boot {
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let flash = SimFlash::<W>::from_bytes(template(model, base).to_vec(), model.erased, 1);
    let mut fw = Firmware::start(flash, platform(model.erased), &mut buf).expect("boot");
    let mut serial = ChunkedSerial {
        input: stream,
        sizes,
        turn: 0,
        output: Vec::new(),
    };
    let mut clock = StepClock::default();
    while !serial.input.is_empty() {
        fw.poll(&mut serial, &mut buf, &mut clock)
            .expect("this serial port never fails");
        if let Some(s) = fw.session() {
            assert!(s.next <= s.len, "{s:?}");
            assert!(s.len as usize <= SLOT_LEN.min(MAX_IMAGE_LEN), "{s:?}");
            assert!(
                (s.next as usize).is_multiple_of(W) || s.next == s.len,
                "{s:?}"
            );
        }
    }
    let mut decoder = FrameDecoder::new();
    let responses: Vec<Response> = serial
        .output
        .iter()
        .filter_map(|&b| decoder.push::<Response>(b))
        .map(|r| r.expect("the firmware sends only valid frames"))
        .collect();
    assert_eq!(responses.len(), requests.len(), "one answer per frame");
    let longest = requests
        .iter()
        .flatten()
        .filter_map(|r| match r.command {
            Command::Begin { len, .. } => Some(len),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    for (request, response) in requests.iter().zip(&responses) {
        match request {
            Ok(r) => assert_eq!(response.id, r.id),
            Err(_) => {
                assert_eq!(response.id, UNKNOWN_ID);
                assert!(
                    matches!(
                        response.reply,
                        Reply::Nak {
                            reason: NakReason::BadFrame,
                            ..
                        }
                    ),
                    "{response:?}"
                );
            }
        }
        if let Reply::Ack { next } | Reply::Nak { next, .. } = response.reply {
            assert!(next <= longest, "{response:?} beyond {longest}");
        }
    }
    booted_image(&fw, &buf);
    fw.booted().boot.clone()
}

// ---------------------------------------------------------------------------------------
// boot_from_flash

/// Bytes of each record sector an input may set (the commit record, attempt and confirm).
pub const RECORD_WINDOW: usize = 48;
/// Bytes of each slot an input may set (a policy-only image and some).
pub const SLOT_WINDOW: usize = 1792;

/// The flash ranges a [`boot_from_flash`] input overlays, in order: the records of A and
/// B, then the first bytes of slots A and B.
pub fn boot_window() -> [Range<usize>; 4] {
    let rec = |s| record_sector(s) as usize..record_sector(s) as usize + RECORD_WINDOW;
    let slot = |s| slot_start(s) as usize..slot_start(s) as usize + SLOT_WINDOW;
    [rec(Slot::A), rec(Slot::B), slot(Slot::A), slot(Slot::B)]
}

/// Config bit of a [`boot_from_flash`] input: rewrite each slot's image CRC (at the length
/// its commit record names) and the record's copy of it.
pub const REPAIR_IMAGES: u8 = 0x20;
/// Config bit: rewrite each commit record's own CRC.
pub const RESEAL_RECORDS: u8 = 0x40;

/// The layout of a [`boot_from_flash`] input. Byte 0: bits 0-2 the flash model
/// ([`Model::from_bits`]); bits 3-4 the flash underneath (0 erased, 1 the old image, 2-3
/// the old and the new one); [`REPAIR_IMAGES`]; [`RESEAL_RECORDS`]. The rest replaces
/// the flash bytes of [`boot_window`], in order (the flash underneath shows where the
/// input ends).
pub fn boot_input(model: Model, base: Base, flags: u8, window: &[u8]) -> Vec<u8> {
    let base = match base {
        Base::Erased => 0,
        Base::Old => 1,
        Base::OldAndNew => 2,
    };
    let mut out = vec![model.bits() | base << 3 | flags];
    out.extend_from_slice(window);
    out
}

/// The bytes of [`boot_window`] in `contents`.
pub fn window_of(contents: &[u8]) -> Vec<u8> {
    boot_window()
        .into_iter()
        .flat_map(|r| contents[r].to_vec())
        .collect()
}

/// Arbitrary flash contents -> boot selection (layout: [`boot_input`]). Never a panic,
/// and, checked against an independent reading of the flash (the commit record, the
/// image validated with [`ValidImage::validate`] and the firmware's key, the attempt and
/// confirm flags):
///
/// * boot on a healthy flash succeeds;
/// * it boots a slot that reads as bootable, with the highest sequence among those, whose
///   image validates and is the one left in the buffer; or the fallback when no slot is
///   bootable;
/// * it writes nothing but the attempt flag of a test boot;
/// * the slot states it reports agree with the reading;
/// * booting again boots the same confirmed image, or reverts a test boot that was not
///   confirmed (never boots it twice).
pub fn boot_from_flash(data: &[u8]) {
    let mut input = Bytes::new(data);
    let config = input.u8();
    let model = Model::from_bits(config);
    let base = match (config >> 3) & 3 {
        0 => Base::Erased,
        1 => Base::Old,
        _ => Base::OldAndNew,
    };
    let mut contents = template(model, base).to_vec();
    let mut overlay = input.rest().iter();
    'fill: for range in boot_window() {
        for b in &mut contents[range] {
            match overlay.next() {
                Some(&v) => *b = v,
                None => break 'fill,
            }
        }
    }
    if config & REPAIR_IMAGES != 0 {
        for slot in Slot::ALL {
            repair_image(&mut contents, slot);
        }
    }
    if config & RESEAL_RECORDS != 0 {
        for slot in Slot::ALL {
            let rec = record_sector(slot) as usize;
            let crc = crc32(&contents[rec..rec + 28]);
            contents[rec + 28..rec + 32].copy_from_slice(&crc.to_le_bytes());
        }
    }
    with_write_size!(model.write_size, boot_twice(model, contents))
}

/// Give the image in `slot` (at the length its commit record names) a correct CRC, and
/// copy it into the record.
fn repair_image(contents: &mut [u8], slot: Slot) {
    let rec = record_sector(slot) as usize;
    let len = u32::from_le_bytes(contents[rec + 8..rec + 12].try_into().expect("4 bytes")) as usize;
    if !(TRAILER_LEN..=SLOT_LEN).contains(&len) {
        return;
    }
    let start = slot_start(slot) as usize;
    let body = start + len - TRAILER_LEN;
    let crc = crc32(&contents[start..body]).to_le_bytes();
    contents[body..body + 4].copy_from_slice(&crc);
    contents[rec + 12..rec + 16].copy_from_slice(&crc);
}

/// A slot as an independent reading of the flash finds it bootable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Bootable {
    sequence: u64,
    len: usize,
    confirmed: bool,
}

fn read_slot(contents: &[u8], slot: Slot, platform: &Platform) -> Option<Bootable> {
    let rec = record_sector(slot) as usize;
    let at = |offset: u32, len: usize| {
        let start = rec + offset as usize;
        &contents[start..start + len]
    };
    let record: [u8; COMMIT_LEN] = at(COMMIT_AT, COMMIT_LEN).try_into().expect("32 bytes");
    let CommitField::Valid(commit) = Commit::decode(&record, slot, platform.erased) else {
        return None;
    };
    let len = commit.len as usize;
    if len > MAX_IMAGE_LEN {
        return None;
    }
    let start = slot_start(slot) as usize;
    let image = ValidImage::validate(&contents[start..start + len], &platform.key).ok()?;
    if image.sequence() != commit.sequence || image.crc() != commit.image_crc {
        return None;
    }
    let confirmed = at(CONFIRM_AT, FLAG_LEN) == CONFIRM_MAGIC;
    let attempted = at(ATTEMPT_AT, FLAG_LEN)
        .iter()
        .any(|&b| b != platform.erased);
    (confirmed || !attempted).then_some(Bootable {
        sequence: commit.sequence,
        len,
        confirmed,
    })
}

fn boot_twice<const W: usize>(model: Model, contents: Vec<u8>) {
    let first = boot_checked::<W>(model, contents);
    let second = boot_checked::<W>(model, first.1);
    match (first.0.boot, second.0.boot) {
        (Boot::Fallback, b) => assert_eq!(b, Boot::Fallback),
        (
            Boot::Image {
                slot,
                sequence,
                confirmed: true,
                ..
            },
            b,
        ) => assert!(
            matches!(b, Boot::Image { slot: s, sequence: q, confirmed: true, .. }
                if s == slot && q == sequence),
            "a confirmed boot changed on the next boot: {b:?}"
        ),
        (
            Boot::Image {
                slot,
                confirmed: false,
                ..
            },
            b,
        ) => assert!(
            !matches!(b, Boot::Image { slot: s, .. } if s == slot),
            "a test boot that was not confirmed booted again: {b:?}"
        ),
    }
}

/// Boot from `contents`, check it against the independent reading; returns the outcome
/// and the flash afterwards.
fn boot_checked<const W: usize>(model: Model, contents: Vec<u8>) -> (BootOutcome, Vec<u8>) {
    let platform = platform(model.erased);
    let reading = Slot::ALL.map(|s| read_slot(&contents, s, &platform));
    let mut flash = SimFlash::<W>::from_bytes(contents.clone(), model.erased, 1);
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let outcome = boot::boot(&mut flash, &platform, &mut buf).expect("boot of a healthy flash");
    let best = reading.iter().flatten().map(|r| r.sequence).max();
    let mut expected = contents;
    match &outcome.boot {
        Boot::Fallback => {
            assert_eq!(best, None, "fallback although {reading:?}");
            assert_eq!(outcome.image_len, 0);
        }
        Boot::Image {
            slot,
            sequence,
            style,
            confirmed,
        } => {
            let r = reading[slot.index()]
                .unwrap_or_else(|| panic!("booted slot {slot}, which is not bootable"));
            assert_eq!(Some(*sequence), best, "not the highest: {reading:?}");
            assert_eq!((r.sequence, r.confirmed), (*sequence, *confirmed));
            assert_eq!(outcome.image_len, r.len);
            let start = slot_start(*slot) as usize;
            let image = &expected[start..start + r.len];
            assert_eq!(&buf[..r.len], image, "the buffer holds another image");
            let valid = ValidImage::validate(image, &platform.key).expect("checked above");
            assert_eq!(valid.style_name(), style.as_str());
            if !confirmed {
                let at = record_sector(*slot) as usize + ATTEMPT_AT as usize;
                expected[at..at + FLAG_LEN].copy_from_slice(&ATTEMPT_MAGIC);
            }
        }
    }
    assert!(
        flash.contents() == expected.as_slice(),
        "boot wrote more than the attempt flag"
    );
    for slot in Slot::ALL {
        let state = outcome.slots[slot.index()];
        let booted = outcome.slot() == Some(slot);
        let want = reading[slot.index()].map(|r| match (r.confirmed, booted) {
            (true, _) => SlotState::Confirmed {
                sequence: r.sequence,
            },
            (false, true) => SlotState::Attempted {
                sequence: r.sequence,
            },
            (false, false) => SlotState::Pending {
                sequence: r.sequence,
            },
        });
        match want {
            Some(w) => assert_eq!(state, w, "slot {slot}"),
            None => assert!(
                !matches!(
                    state,
                    SlotState::Confirmed { .. } | SlotState::Pending { .. }
                ),
                "slot {slot} reported {state:?} but is not bootable"
            ),
        }
    }
    (outcome, expected)
}

// ---------------------------------------------------------------------------------------
// flash_session

/// Which real image an operation of [`flash_session`] uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Which {
    /// [`new_image`] (sequence 2).
    New,
    /// [`old_image`] (sequence 1: stale once it runs).
    Old,
}

impl Which {
    fn bytes(self) -> &'static [u8] {
        match self {
            Which::New => new_image(),
            Which::Old => old_image(),
        }
    }
}

/// One step of a [`flash_session`] input.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Op {
    /// This build's hello.
    Hello,
    /// Begin with the real image's length and digest.
    Begin(Which),
    /// The real image's next chunk, at the offset the firmware expects.
    NextChunk(Which),
    /// Up to `len` bytes of the real image at `offset`.
    ChunkAt(Which, u16, u16),
    /// Finish.
    Finish,
    /// Status.
    Status,
    /// A hello with any version and schema.
    BogusHello(u16, u64),
    /// A Begin with any length and a digest of one repeated byte.
    BogusBegin(u32, u8),
    /// A chunk of any bytes at any offset.
    BogusChunk(u32, Vec<u8>),
    /// A reset: boot again, without the control loop's self-test (commands can arrive
    /// before it, as in `hwirl-fw serve`).
    Reset,
    /// The control loop's self-test of a test boot, and its confirmation.
    SelfTest,
    /// The serial link reconnects.
    LinkReset,
    /// The whole update of the real image, as `hwirl flash` sends it.
    Update(Which),
    /// Cut the power after this many more byte operations (modulo [`CUT_RANGE`]).
    Cut(u16),
}

const OPS: u8 = 14;
const MAX_OPS: usize = 32;
/// Power-cut points are taken modulo this (an update is about 10,000 byte operations).
pub const CUT_RANGE: u64 = 16_384;

impl Op {
    fn read(input: &mut Bytes<'_>) -> Op {
        let b = input.u8();
        let which = if b & 0x80 == 0 {
            Which::New
        } else {
            Which::Old
        };
        match (b & 0x7f) % OPS {
            0 => Op::Hello,
            1 => Op::Begin(which),
            2 => Op::NextChunk(which),
            3 => Op::ChunkAt(which, input.u16(), input.u16()),
            4 => Op::Finish,
            5 => Op::Status,
            6 => Op::BogusHello(input.u16(), input.u64()),
            7 => Op::BogusBegin(input.u32(), input.u8()),
            8 => {
                let offset = input.u32();
                let n = usize::from(input.u8()) * 2;
                Op::BogusChunk(offset, input.take(n).to_vec())
            }
            9 => Op::Reset,
            10 => Op::SelfTest,
            11 => Op::LinkReset,
            12 => Op::Update(which),
            _ => Op::Cut(input.u16()),
        }
    }

    /// Append the bytes [`Op::read`] reads back as this.
    pub fn write(&self, out: &mut Vec<u8>) {
        let code = |c: u8, w: &Which| c | if *w == Which::Old { 0x80 } else { 0 };
        match self {
            Op::Hello => out.push(0),
            Op::Begin(w) => out.push(code(1, w)),
            Op::NextChunk(w) => out.push(code(2, w)),
            Op::ChunkAt(w, offset, len) => {
                out.push(code(3, w));
                out.extend_from_slice(&offset.to_le_bytes());
                out.extend_from_slice(&len.to_le_bytes());
            }
            Op::Finish => out.push(4),
            Op::Status => out.push(5),
            Op::BogusHello(v, s) => {
                out.push(6);
                out.extend_from_slice(&v.to_le_bytes());
                out.extend_from_slice(&s.to_le_bytes());
            }
            Op::BogusBegin(len, d) => {
                out.push(7);
                out.extend_from_slice(&len.to_le_bytes());
                out.push(*d);
            }
            Op::BogusChunk(offset, data) => {
                assert!(data.len() <= 510 && data.len().is_multiple_of(2));
                out.push(8);
                out.extend_from_slice(&offset.to_le_bytes());
                out.push((data.len() / 2) as u8);
                out.extend_from_slice(data);
            }
            Op::Reset => out.push(9),
            Op::SelfTest => out.push(10),
            Op::LinkReset => out.push(11),
            Op::Update(w) => out.push(code(12, w)),
            Op::Cut(k) => {
                out.push(13);
                out.extend_from_slice(&k.to_le_bytes());
            }
        }
    }
}

/// The layout of a [`flash_session`] input. Byte 0: bits 0-2 the flash model
/// ([`Model::from_bits`]); bit 3: start from an erased flash (else from the old image,
/// confirmed); bit 4: no power cut at first. Bytes 1-2 (only with a cut): the first cut
/// point, in byte operations from power-on, modulo [`CUT_RANGE`]. Then up to 32 [`Op`]s
/// ([`Op::Cut`] sets the next cut point).
pub fn session_input(model: Model, old: bool, cut: Option<u16>, ops: &[Op]) -> Vec<u8> {
    let mut out =
        vec![model.bits() | if old { 0 } else { 0x08 } | if cut.is_none() { 0x10 } else { 0 }];
    if let Some(c) = cut {
        out.extend_from_slice(&c.to_le_bytes());
    }
    for op in ops {
        op.write(&mut out);
    }
    out
}

/// What [`flash_session`] saw: for tests that check a seed still means what it meant.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SessionRun {
    /// Power cuts that happened.
    pub cuts: usize,
    /// What booted after each cut (`None`: the fallback).
    pub after_cuts: Vec<Option<u64>>,
    /// Replies the firmware gave.
    pub replies: Vec<Reply>,
}

/// Model-based: a fuzzer-chosen sequence of protocol messages, resets and self-tests
/// ([`session_input`]) on a flash holding the old image (or none), with fuzzer-chosen
/// power cuts; after each cut the power comes back (a boot; commands may arrive before
/// the control loop's self-test, as in `hwirl-fw serve`). Never a panic, and:
///
/// * after every operation that may change what runs, the image the firmware would drive
///   with is the one it reports, validates, and is the old or the new image;
/// * after every cut, the firmware boots the old or the new image (validated, byte for
///   byte one of them), never an invalid one, and never nothing when the old image
///   existed; once the firmware answered that the new image is confirmed, it boots the
///   new image;
/// * at the end, after a power cycle and the self-test, an uncut update of the new image
///   completes (or is refused as stale because the new image already runs), and the next
///   power-on boots it.
pub fn flash_session(data: &[u8]) {
    session_run(data);
}

/// [`flash_session`], returning what it saw.
pub fn session_run(data: &[u8]) -> SessionRun {
    let mut input = Bytes::new(data);
    let config = input.u8();
    let model = Model::from_bits(config);
    let old = config & 0x08 == 0;
    let cut = (config & 0x10 == 0).then(|| u64::from(input.u16()) % CUT_RANGE);
    let mut ops = Vec::new();
    while !input.is_empty() && ops.len() < MAX_OPS {
        ops.push(Op::read(&mut input));
    }
    with_write_size!(model.write_size, session(model, old, cut, &ops))
}

/// The image the firmware would drive with must be the one it reports, and the old or
/// the new one.
fn check_pilot<const W: usize>(fw: &Firmware<SimFlash<W>>, buf: &[u8]) {
    let bytes = booted_image(fw, buf);
    assert!(
        bytes.is_empty() || bytes == old_image() || bytes == new_image(),
        "runs an image that is neither the old nor the new one"
    );
}

/// What the session has seen so far, and what must hold after a cut.
#[derive(Debug, Default)]
struct Expect {
    old: bool,
    new_confirmed: bool,
}

impl Expect {
    fn check_boot<const W: usize>(&self, fw: &Firmware<SimFlash<W>>, buf: &[u8]) {
        check_pilot(fw, buf);
        let booted = fw.booted().sequence();
        if self.old {
            assert!(
                booted.is_some(),
                "nothing booted although the old image existed"
            );
        }
        if self.new_confirmed {
            assert_eq!(booted, Some(2), "the confirmed new image was lost");
        }
    }
}

/// Power comes back after a cut: the RAM state is gone, the firmware boots (uncut), and
/// what it boots is checked.
fn power_on<const W: usize>(
    fw: Firmware<SimFlash<W>>,
    buf: &mut [u8],
    expect: &Expect,
    run: &mut SessionRun,
) -> Firmware<SimFlash<W>> {
    let platform = *fw.platform();
    let mut flash = fw.into_flash();
    flash.power_on();
    let fw = Firmware::start(flash, platform, buf).expect("an uncut boot");
    expect.check_boot(&fw, buf);
    run.cuts += 1;
    run.after_cuts.push(fw.booted().sequence());
    fw
}

fn session<const W: usize>(model: Model, old: bool, cut: Option<u64>, ops: &[Op]) -> SessionRun {
    let platform = platform(model.erased);
    let base = if old { Base::Old } else { Base::Erased };
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let mut flash = SimFlash::<W>::from_bytes(template(model, base).to_vec(), model.erased, 7);
    flash.set_power_budget(cut);
    let mut fw = Firmware::new(flash, platform);
    let mut host = Host::default();
    let mut expect = Expect {
        old,
        new_confirmed: false,
    };
    let mut run = SessionRun::default();
    if fw.reboot(&mut buf).is_err() {
        fw = power_on(fw, &mut buf, &expect, &mut run);
    }
    for op in ops {
        let reply = match op {
            Op::Hello => Some(host.send(&mut fw, Command::hello(), &mut buf)),
            Op::Begin(w) => {
                let image = w.bytes();
                let begin = Command::Begin {
                    len: image.len() as u32,
                    digest: image_digest(image),
                };
                Some(host.send(&mut fw, begin, &mut buf))
            }
            Op::NextChunk(w) => {
                let next = fw.session().map_or(0, |s| s.next as usize);
                Some(host.send(&mut fw, chunk(w.bytes(), next, CHUNK_LEN), &mut buf))
            }
            Op::ChunkAt(w, offset, len) => {
                let image = w.bytes();
                let offset = usize::from(*offset) % image.len();
                let c = chunk(image, offset, usize::from(*len));
                Some(host.send(&mut fw, c, &mut buf))
            }
            Op::Finish => Some(host.send(&mut fw, Command::Finish, &mut buf)),
            Op::Status => Some(host.send(&mut fw, Command::Status, &mut buf)),
            Op::BogusHello(version, schema) => {
                let hello = Command::Hello {
                    version: *version,
                    schema: *schema,
                };
                Some(host.send(&mut fw, hello, &mut buf))
            }
            Op::BogusBegin(len, d) => {
                let begin = Command::Begin {
                    len: *len,
                    digest: [*d; 32],
                };
                Some(host.send(&mut fw, begin, &mut buf))
            }
            Op::BogusChunk(offset, data) => {
                let data = heapless::Vec::from_slice(data).expect("at most 510 bytes");
                let c = Command::Chunk {
                    offset: *offset,
                    data,
                };
                Some(host.send(&mut fw, c, &mut buf))
            }
            Op::Reset => {
                // A flash error here is a cut, handled below.
                let _ = fw.reboot(&mut buf);
                None
            }
            Op::SelfTest => {
                let _ = fw.test_and_confirm(&mut buf, &mut host.clock);
                None
            }
            Op::LinkReset => {
                fw.link_reset();
                None
            }
            Op::Update(w) => Some(host.update(&mut fw, w.bytes(), &mut buf)),
            Op::Cut(k) => {
                fw.flash_mut()
                    .set_power_budget(Some(u64::from(*k) % CUT_RANGE));
                None
            }
        };
        if fw.flash().is_off() {
            // Whatever the firmware answered while the power failed never left it.
            fw = power_on(fw, &mut buf, &expect, &mut run);
            continue;
        }
        if let Some(reply) = reply {
            if let Reply::Booted(Boot::Image {
                sequence: 2,
                confirmed: true,
                ..
            }) = reply
            {
                expect.new_confirmed = true;
            }
            run.replies.push(reply);
        }
        if matches!(
            op,
            Op::Finish | Op::Update(_) | Op::Reset | Op::SelfTest | Op::Begin(_)
        ) {
            check_pilot(&fw, &buf);
        }
    }

    // A last power cycle (uncut), then the control loop's self-test of a test boot.
    fw.flash_mut().set_power_budget(None);
    let mut fw = Firmware::start(fw.into_flash(), platform, &mut buf).expect("an uncut boot");
    expect.check_boot(&fw, &buf);
    let mut clock = StepClock::default();
    assert_eq!(fw.test_and_confirm(&mut buf, &mut clock), Ok(true));
    check_pilot(&fw, &buf);

    // The host retries, uncut: the update completes.
    let r = Host::default().update(&mut fw, new_image(), &mut buf);
    assert!(
        matches!(
            r,
            Reply::Booted(Boot::Image {
                sequence: 2,
                confirmed: true,
                ..
            }) | Reply::Refused(Refusal::Stale { booted: 2 })
        ),
        "the retried update: {r:?}"
    );
    let fw = Firmware::start(fw.into_flash(), platform, &mut buf).expect("boot after the retry");
    assert!(
        matches!(
            fw.booted().boot,
            Boot::Image {
                sequence: 2,
                confirmed: true,
                ..
            }
        ),
        "{:?}",
        fw.booted().boot
    );
    check_pilot(&fw, &buf);
    run
}
