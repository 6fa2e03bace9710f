//! The flashing protocol between the workstation (`hwirl flash`) and a vehicle's firmware
//! (`hwirl-fw serve`): its messages, their framing and the checks both sides make. Host and
//! firmware use this one definition, so they cannot drift apart silently.
//!
//! # Frames
//!
//! A frame is one postcard-encoded message followed by its CRC-32 (ISO-HDLC, the zlib CRC,
//! little-endian; postcard's `use-crc` flavor), COBS-encoded, between two `0x00`
//! delimiters. COBS removes every zero from the body, so a receiver that lost bytes
//! resynchronises at the next delimiter; the leading delimiter makes a lost trailing one
//! cost one frame, not two (the empty frame between two delimiters is skipped). The CRC
//! turns every damaged frame into a [`FrameError`], never into a wrong message.
//! Worst-case sizes are constants ([`MAX_FRAME_LEN`]), so both sides use fixed buffers.
//!
//! ```text
//! | 0x00 | COBS( postcard(Request | Response) ++ CRC-32 LE ) | 0x00 |
//! ```
//!
//! # Exchange
//!
//! The host sends [`Request`]s, the firmware answers each with one [`Response`] carrying
//! the same `id` (a retransmitted request keeps its id; the host ignores answers to other
//! ids, so late duplicates cannot be mistaken for progress).
//!
//! 1. [`Command::Hello`] with [`PROTOCOL_VERSION`] and [`SCHEMA_HASH`]: the firmware
//!    answers [`Reply::Info`] (its version, slots, sequence numbers, public key id, what it
//!    booted) or [`Refusal::Version`] / [`Refusal::Schema`]; the host refuses an `Info`
//!    whose version or schema differ from its own.
//! 2. [`Command::Begin`] with the image length and SHA-256 digest: the firmware prepares
//!    the inactive slot and answers [`Reply::Ack`] with the next offset it expects: 0 for a
//!    new update, or where it stopped when the same digest was already being received (a
//!    resumed session).
//! 3. [`Command::Chunk`]s from that offset. Chunks are idempotent: one below the expected
//!    offset is acknowledged without being written again, one beyond it is NAKed with the
//!    expected offset.
//! 4. [`Command::Finish`]: the firmware checks the digest and the whole image (CRC,
//!    signature, contents), writes the boot record, reboots into the new image in its test
//!    state, runs its self-test, confirms it and answers [`Reply::Booted`]. A refused image
//!    is answered [`Reply::Refused`] and never booted.
//!
//! A frame that fails to decode is answered [`Reply::Nak`] with [`NakReason::BadFrame`]
//! (id [`UNKNOWN_ID`]); the host retransmits with a bounded backoff.
//!
//! ```
//! use hwirl_core::wire::{Command, FrameDecoder, MAX_FRAME_LEN, Request, encode_frame};
//!
//! let hello = Request { id: 1, command: Command::hello() };
//! let mut frame = [0u8; MAX_FRAME_LEN];
//! let n = encode_frame(&hello, &mut frame).unwrap();
//! assert_eq!((frame[0], frame[n - 1]), (0, 0)); // the delimiters, and the only zeros
//! assert!(frame[1..n - 1].iter().all(|&b| b != 0));
//!
//! let mut decoder = FrameDecoder::new();
//! let mut got = None;
//! for &b in &frame[..n] {
//!     if let Some(message) = decoder.push::<Request>(b) {
//!         got = Some(message.unwrap());
//!     }
//! }
//! assert_eq!(got, Some(hello));
//! ```

use core::fmt;

use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize, de::DeserializeOwned};
use sha2::Digest as _;

use crate::image::{ImageError, PublicKey};

/// The protocol version this code speaks. A firmware and a host with different versions
/// refuse each other in the hello exchange.
pub const PROTOCOL_VERSION: u16 = 1;

/// Largest number of image bytes in one [`Command::Chunk`].
pub const CHUNK_LEN: usize = 512;

/// Size of an image digest (SHA-256).
pub const DIGEST_LEN: usize = 32;

/// Size of a public key id: the first bytes of the SHA-256 of the key.
pub const KEY_ID_LEN: usize = 8;

/// Largest length of the firmware version string in [`Info`].
pub const FIRMWARE_NAME_LEN: usize = 24;

/// Largest length of a style name in [`Boot`] (the image format's limit).
pub const STYLE_LEN: usize = crate::image::STYLE_NAME_LEN;

/// The id of a [`Reply::Nak`] for a frame that could not be decoded (so its id is unknown).
pub const UNKNOWN_ID: u16 = u16::MAX;

/// The message schema, written out: what [`SCHEMA_HASH`] hashes. Any change to a message
/// below must change this text (a test pins the encoding of every message and every
/// worst-case size, so a change that forgets it fails there).
pub const SCHEMA: &str = "hwirl-wire 1; \
Request{id:u16,command:Command}; \
Command=Hello{version:u16,schema:u64}|Begin{len:u32,digest:[u8;32]}|\
Chunk{offset:u32,data:Vec<u8,512>}|Finish|Status; \
Response{id:u16,reply:Reply}; \
Reply=Info(Info)|Ack{next:u32}|Nak{reason:NakReason,next:u32}|Booted(Boot)|Refused(Refusal); \
Info{version:u16,schema:u64,firmware:String<24>,key_id:[u8;8],write_size:u32,\
slot_capacity:u32,slots:[SlotState;2],boot:Boot}; \
SlotState=Empty|Incomplete|Invalid{error:ImageError}|Pending{sequence:u64}|\
Attempted{sequence:u64}|Confirmed{sequence:u64}; \
Boot=Image{slot:Slot,sequence:u64,style:String<16>,confirmed:bool}|Fallback; Slot=A|B; \
NakReason=BadFrame|OutOfOrder|Misaligned; \
Refusal=Version{firmware:u16}|Schema{firmware:u64}|NoHello|TooLong{max:u32}|NoSession|\
Digest|Image(ImageError)|Stale{booted:u64}|Flash|SelfTest; \
ImageError=TooShort|TooLong|Magic|HeaderSize{found:u16}|LoadAddress|Flags{flags:u32}|\
BodySize{found:u32}|TlvArea|Length{declared:u32}|Tlv{kind:u16}|MissingTlv{kind:u16}|Hash|KeyHash|\
Signature|PayloadMagic|Version{found:u16}|Shape|\
SectionTable|SectionBounds{kind:u8}|FeatureCount{d:u8}|ProjectionLayout|\
StyleName|PolicyAction{group:u16}|ProjectionParameter|ProjectionScale{feature:u8}|\
PairIndex{position:u16}|QuantizedValue{kind:u8}|RewardScale";

/// FNV-1a (64 bit) of [`SCHEMA`]: exchanged in the hello so that a host and a firmware
/// built from different message definitions refuse each other.
pub const SCHEMA_HASH: u64 = fnv1a64(SCHEMA.as_bytes());

/// 64-bit FNV-1a of `bytes` (usable in constants).
pub const fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let mut i = 0;
    while i < bytes.len() {
        // `i < bytes.len()`: in bounds; the additions cannot overflow a usize.
        #[allow(clippy::indexing_slicing, clippy::arithmetic_side_effects)]
        {
            hash ^= bytes[i] as u64;
            i += 1;
        }
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

/// A SHA-256 image digest.
pub type Digest = [u8; DIGEST_LEN];

/// A message from the host to the firmware.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Request {
    /// Chosen by the host, echoed in the response; a retransmission keeps it.
    pub id: u16,
    /// What the host asks for.
    pub command: Command,
}

/// What the host asks the firmware to do.
// Fixed size on purpose: a chunk lives in a fixed buffer, never on a heap.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum Command {
    /// Open the session: the host's protocol version and schema hash.
    Hello {
        /// [`PROTOCOL_VERSION`] of the host.
        version: u16,
        /// [`SCHEMA_HASH`] of the host.
        schema: u64,
    },
    /// Start (or resume) receiving an image of `len` bytes with SHA-256 `digest`.
    Begin {
        /// The image length in bytes.
        len: u32,
        /// SHA-256 of the image.
        digest: Digest,
    },
    /// Image bytes at `offset`.
    Chunk {
        /// Offset of the first byte in the image.
        offset: u32,
        /// The bytes, at most [`CHUNK_LEN`].
        data: heapless::Vec<u8, CHUNK_LEN>,
    },
    /// All bytes sent: check, commit, boot and self-test the image.
    Finish,
    /// What the firmware booted and holds (answered with [`Reply::Info`]).
    Status,
}

impl Command {
    /// The hello of this build.
    pub const fn hello() -> Command {
        Command::Hello {
            version: PROTOCOL_VERSION,
            schema: SCHEMA_HASH,
        }
    }
}

/// A message from the firmware to the host.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Response {
    /// The id of the request answered ([`UNKNOWN_ID`] for an undecodable frame).
    pub id: u16,
    /// The answer.
    pub reply: Reply,
}

/// The firmware's answer.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum Reply {
    /// The firmware and what it holds (answer to Hello and Status).
    Info(Info),
    /// Accepted; the next image offset the firmware expects.
    Ack {
        /// The next offset expected (the image length when all bytes are in).
        next: u32,
    },
    /// Not accepted; send again from `next`.
    Nak {
        /// Why.
        reason: NakReason,
        /// The next offset expected.
        next: u32,
    },
    /// The update is done: what the firmware booted after it.
    Booted(Boot),
    /// The request is refused (the session cannot go on as asked).
    Refused(Refusal),
}

/// What a firmware reports about itself in the hello exchange.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Info {
    /// The firmware's [`PROTOCOL_VERSION`].
    pub version: u16,
    /// The firmware's [`SCHEMA_HASH`].
    pub schema: u64,
    /// Firmware name and version, e.g. `hwirl-fw 0.1.0`.
    pub firmware: heapless::String<FIRMWARE_NAME_LEN>,
    /// Id of the public key images must be signed for ([`key_id`]).
    pub key_id: [u8; KEY_ID_LEN],
    /// The flash's write granularity in bytes.
    pub write_size: u32,
    /// The largest image a slot holds.
    pub slot_capacity: u32,
    /// Slots A and B.
    pub slots: [SlotState; 2],
    /// What is running.
    pub boot: Boot,
}

/// What an image slot holds, as the boot step found it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum SlotState {
    /// No boot record and nothing written.
    Empty,
    /// No boot record, but not erased: an update that did not finish.
    Incomplete,
    /// A boot record, but the image fails validation: never booted.
    Invalid {
        /// The first failed check.
        error: ImageError,
    },
    /// Valid and committed, not yet booted: the next boot tests it.
    Pending {
        /// The image's sequence number.
        sequence: u64,
    },
    /// Booted in the test state and not confirmed: running its self-test now if it is the
    /// booted slot, else reverted.
    Attempted {
        /// The image's sequence number.
        sequence: u64,
    },
    /// Valid and confirmed by a successful self-test.
    Confirmed {
        /// The image's sequence number.
        sequence: u64,
    },
}

/// One of the two image slots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, MaxSize)]
pub enum Slot {
    /// The first slot.
    A,
    /// The second slot.
    B,
}

impl Slot {
    /// Both slots.
    pub const ALL: [Slot; 2] = [Slot::A, Slot::B];

    /// 0 for A, 1 for B.
    pub const fn index(self) -> usize {
        match self {
            Slot::A => 0,
            Slot::B => 1,
        }
    }

    /// The other slot.
    pub const fn other(self) -> Slot {
        match self {
            Slot::A => Slot::B,
            Slot::B => Slot::A,
        }
    }
}

impl fmt::Display for Slot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Slot::A => "A",
            Slot::B => "B",
        })
    }
}

/// What the firmware drives with.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum Boot {
    /// A validated image from a slot.
    Image {
        /// The slot.
        slot: Slot,
        /// The image's sequence number.
        sequence: u64,
        /// The image's style name.
        style: heapless::String<STYLE_LEN>,
        /// Whether the image is confirmed (false while it runs its self-test).
        confirmed: bool,
    },
    /// No valid image: the built-in fallback policy (stay in lane, leave it when a
    /// collision is imminent).
    Fallback,
}

impl fmt::Display for Boot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Boot::Image {
                slot,
                sequence,
                style,
                confirmed,
            } => {
                let state = if *confirmed { "confirmed" } else { "testing" };
                write!(
                    f,
                    "slot {slot}, sequence {sequence}, style {style} ({state})"
                )
            }
            Boot::Fallback => f.write_str("no valid image: the built-in fallback policy"),
        }
    }
}

/// Why a frame was not accepted (the host sends again).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum NakReason {
    /// The frame did not decode (COBS, CRC or message).
    BadFrame,
    /// A chunk beyond the next expected offset.
    OutOfOrder,
    /// A chunk whose length is not a multiple of the flash write size and does not end
    /// the image.
    Misaligned,
}

/// Why the firmware refused a request.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum Refusal {
    /// The host speaks another protocol version.
    Version {
        /// The firmware's version.
        firmware: u16,
    },
    /// The host was built from other message definitions.
    Schema {
        /// The firmware's schema hash.
        firmware: u64,
    },
    /// A command before a successful Hello.
    NoHello,
    /// The image does not fit a slot.
    TooLong {
        /// The largest image a slot holds.
        max: u32,
    },
    /// A chunk or Finish without a session (send Begin).
    NoSession,
    /// The received bytes do not have the digest announced in Begin.
    Digest,
    /// The image fails validation (CRC, signature, contents): never booted.
    Image(ImageError),
    /// The image's sequence number is not above the booted image's.
    Stale {
        /// The booted image's sequence number.
        booted: u64,
    },
    /// The flash reported an error.
    Flash,
    /// The new image failed its self-test and was reverted.
    SelfTest,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::Version { firmware } => write!(
                f,
                "protocol version mismatch: firmware speaks {firmware}, host {PROTOCOL_VERSION}"
            ),
            Refusal::Schema { firmware } => write!(
                f,
                "message schema mismatch: firmware {firmware:016x}, host {SCHEMA_HASH:016x} \
                 (host and firmware were built from different protocol definitions)"
            ),
            Refusal::NoHello => f.write_str("command before the hello exchange"),
            Refusal::TooLong { max } => write!(f, "image too long for a slot ({max} bytes)"),
            Refusal::NoSession => f.write_str("no update in progress (send Begin first)"),
            Refusal::Digest => f.write_str("received bytes do not match the announced digest"),
            Refusal::Image(e) => write!(f, "image refused: {e}"),
            Refusal::Stale { booted } => write!(
                f,
                "image sequence number is not above the booted image's ({booted})"
            ),
            Refusal::Flash => f.write_str("flash error on the vehicle"),
            Refusal::SelfTest => f.write_str("the new image failed its self-test and was reverted"),
        }
    }
}

/// Why received bytes are not a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FrameError {
    /// More bytes before a delimiter than the largest frame: the frame is dropped.
    Overflow,
    /// The bytes are not valid COBS.
    Cobs,
    /// The CRC does not match: bytes were damaged, lost or added.
    Crc,
    /// The CRC matched but the bytes are not a message of this schema.
    Decode,
}

impl core::error::Error for FrameError {}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FrameError::Overflow => "frame longer than the largest message",
            FrameError::Cobs => "frame is not valid COBS",
            FrameError::Crc => "frame CRC mismatch",
            FrameError::Decode => "frame is not a message of this protocol",
        })
    }
}

/// Largest postcard message plus its CRC.
pub const MAX_PAYLOAD_LEN: usize =
    max(Request::POSTCARD_MAX_SIZE, Response::POSTCARD_MAX_SIZE).saturating_add(4);

/// Largest frame on the wire: the COBS-encoded payload and the two delimiters.
pub const MAX_FRAME_LEN: usize = cobs::max_encoding_length(MAX_PAYLOAD_LEN).saturating_add(2);

const _: () = assert!(MAX_FRAME_LEN < 1024);

const fn max(a: usize, b: usize) -> usize {
    if a > b { a } else { b }
}

const FRAME_CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Encode `message` as one frame into `out`; returns the frame's length (both delimiters
/// included). Fails only if `out` is too small ([`MAX_FRAME_LEN`] always suffices for a
/// [`Request`] or [`Response`]).
pub fn encode_frame<T: Serialize>(message: &T, out: &mut [u8]) -> Result<usize, FrameError> {
    let mut payload = [0u8; MAX_PAYLOAD_LEN];
    let used = postcard::to_slice_crc32(message, &mut payload, FRAME_CRC.digest())
        .map_err(|_| FrameError::Overflow)?
        .len();
    let body = payload.get(..used).ok_or(FrameError::Overflow)?;
    let (first, rest) = out.split_first_mut().ok_or(FrameError::Overflow)?;
    *first = 0;
    let n = cobs::try_encode(body, rest).map_err(|_| FrameError::Overflow)?;
    let delimiter = rest.get_mut(n).ok_or(FrameError::Overflow)?;
    *delimiter = 0;
    Ok(n.saturating_add(2))
}

/// Turns a byte stream into messages: collects bytes up to each `0x00` delimiter, then
/// COBS-decodes, checks the CRC and decodes the message. Holds one frame
/// ([`MAX_FRAME_LEN`] bytes); never allocates, never panics, whatever the input.
#[derive(Clone, Debug)]
pub struct FrameDecoder {
    buf: [u8; MAX_FRAME_LEN],
    len: usize,
    overflow: bool,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        FrameDecoder::new()
    }
}

impl FrameDecoder {
    /// An empty decoder.
    pub const fn new() -> FrameDecoder {
        FrameDecoder {
            buf: [0; MAX_FRAME_LEN],
            len: 0,
            overflow: false,
        }
    }

    /// Forget a partly received frame.
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflow = false;
    }

    /// Feed one byte. At a delimiter, returns the frame's message or why it is not one;
    /// empty frames (two delimiters in a row) are skipped.
    pub fn push<T: DeserializeOwned>(&mut self, byte: u8) -> Option<Result<T, FrameError>> {
        if byte != 0 {
            match self.buf.get_mut(self.len) {
                Some(slot) if !self.overflow => {
                    *slot = byte;
                    self.len = self.len.saturating_add(1);
                }
                _ => self.overflow = true,
            }
            return None;
        }
        let (len, overflow) = (self.len, self.overflow);
        self.reset();
        if overflow {
            return Some(Err(FrameError::Overflow));
        }
        if len == 0 {
            return None;
        }
        let frame = self.buf.get_mut(..len)?;
        Some(decode_payload(frame))
    }
}

/// Decode one COBS frame body (without its delimiter) in place into a message.
pub fn decode_payload<T: DeserializeOwned>(frame: &mut [u8]) -> Result<T, FrameError> {
    let n = cobs::decode_in_place(frame).map_err(|_| FrameError::Cobs)?;
    let payload = frame.get(..n).ok_or(FrameError::Cobs)?;
    // Check the CRC over the whole payload first: postcard checks it over the bytes the
    // message used, so a foreign message would look like damage.
    let body_len = payload.len().checked_sub(4).ok_or(FrameError::Crc)?;
    let (body, crc) = payload.split_at(body_len);
    if crc != FRAME_CRC.checksum(body).to_le_bytes() {
        return Err(FrameError::Crc);
    }
    postcard::from_bytes_crc32(payload, FRAME_CRC.digest()).map_err(|_| FrameError::Decode)
}

/// Incremental SHA-256 of an image, as [`Command::Begin`] names it.
#[derive(Clone, Debug, Default)]
pub struct ImageHasher(sha2::Sha256);

impl ImageHasher {
    /// An empty hash.
    pub fn new() -> ImageHasher {
        ImageHasher(sha2::Sha256::new())
    }

    /// Add bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        self.0.update(bytes);
    }

    /// The digest of everything added.
    pub fn finish(self) -> Digest {
        self.0.finalize().into()
    }
}

/// SHA-256 of `image`.
pub fn image_digest(image: &[u8]) -> Digest {
    let mut h = ImageHasher::new();
    h.update(image);
    h.finish()
}

/// The id of a public key: the first [`KEY_ID_LEN`] bytes of its SHA-256.
pub fn key_id(key: &PublicKey) -> [u8; KEY_ID_LEN] {
    let d = image_digest(key.as_bytes());
    let mut id = [0u8; KEY_ID_LEN];
    for (o, b) in id.iter_mut().zip(d) {
        *o = b;
    }
    id
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    fn frame<T: Serialize>(m: &T) -> Vec<u8> {
        let mut out = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(m, &mut out).unwrap();
        out[..n].to_vec()
    }

    fn decode_all<T: DeserializeOwned>(bytes: &[u8]) -> Vec<Result<T, FrameError>> {
        let mut d = FrameDecoder::new();
        bytes.iter().filter_map(|&b| d.push::<T>(b)).collect()
    }

    fn specimens() -> Vec<Request> {
        let data = heapless::Vec::from_slice(&[0, 1, 2, 0, 255]).unwrap();
        [
            Command::hello(),
            Command::Begin {
                len: 1680,
                digest: [7; 32],
            },
            Command::Chunk { offset: 512, data },
            Command::Finish,
            Command::Status,
        ]
        .into_iter()
        .map(|command| Request { id: 3, command })
        .collect()
    }

    #[test]
    fn every_request_round_trips_through_a_frame() {
        for r in specimens() {
            let f = frame(&r);
            assert!(f.len() <= MAX_FRAME_LEN);
            assert_eq!(decode_all::<Request>(&f), [Ok(r)]);
        }
    }

    #[test]
    fn the_largest_messages_fit_the_largest_frame() {
        let data = heapless::Vec::from_slice(&[0xAB; CHUNK_LEN]).unwrap();
        let r = Request {
            id: u16::MAX,
            command: Command::Chunk {
                offset: u32::MAX,
                data,
            },
        };
        let f = frame(&r);
        assert!(f.len() <= MAX_FRAME_LEN, "{} > {MAX_FRAME_LEN}", f.len());
        assert_eq!(decode_all::<Request>(&f), [Ok(r)]);
        let info = Response {
            id: u16::MAX,
            reply: Reply::Info(Info {
                version: u16::MAX,
                schema: u64::MAX,
                firmware: heapless::String::try_from("x".repeat(24).as_str()).unwrap(),
                key_id: [0xff; 8],
                write_size: u32::MAX,
                slot_capacity: u32::MAX,
                slots: [SlotState::Invalid {
                    error: ImageError::Length { declared: u32::MAX },
                }; 2],
                boot: Boot::Image {
                    slot: Slot::B,
                    sequence: u64::MAX,
                    style: heapless::String::try_from("y".repeat(16).as_str()).unwrap(),
                    confirmed: true,
                },
            }),
        };
        let f = frame(&info);
        assert!(f.len() <= MAX_FRAME_LEN);
        assert_eq!(decode_all::<Response>(&f), [Ok(info)]);
    }

    /// The encoding of every command is pinned: changing a message without changing
    /// [`SCHEMA`] (and so [`SCHEMA_HASH`]) fails here.
    #[test]
    fn schema_is_pinned_by_the_encodings_and_sizes() {
        let encoded: Vec<Vec<u8>> = specimens()
            .iter()
            .map(|r| {
                let mut buf = [0u8; 64];
                postcard::to_slice(r, &mut buf).unwrap().to_vec()
            })
            .collect();
        assert_eq!(encoded[0][..2], [3, 0]);
        assert_eq!(encoded[1][..3], [3, 1, 0x90]);
        assert_eq!(encoded[2], [3, 2, 0x80, 4, 5, 0, 1, 2, 0, 255]);
        assert_eq!(encoded[3], [3, 3]);
        assert_eq!(encoded[4], [3, 4]);
        assert_eq!(
            (Request::POSTCARD_MAX_SIZE, Response::POSTCARD_MAX_SIZE),
            (523, 112)
        );
        assert_eq!(SCHEMA_HASH, fnv1a64(SCHEMA.as_bytes()));
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn damaged_frames_are_errors_and_the_decoder_resynchronises() {
        let a = frame(&specimens()[1]);
        let b = frame(&specimens()[3]);
        // One flipped bit: a CRC (or COBS) error, then the next frame decodes.
        let mut bad = a.clone();
        bad[5] ^= 0x10;
        let mut stream = bad;
        stream.extend_from_slice(&b);
        let got = decode_all::<Request>(&stream);
        assert_eq!(got.len(), 2);
        assert!(got[0].is_err());
        assert_eq!(got[1], Ok(specimens()[3].clone()));
        // A lost trailing delimiter costs nothing: the next frame's leading one ends the
        // frame. Losing both merges two frames into one bad frame.
        let mut merged = a[..a.len() - 1].to_vec();
        merged.extend_from_slice(&b);
        let got = decode_all::<Request>(&merged);
        assert_eq!(
            got,
            [Ok(specimens()[1].clone()), Ok(specimens()[3].clone())]
        );
        let mut merged = a[..a.len() - 1].to_vec();
        merged.extend_from_slice(&b[1..]);
        assert_eq!(decode_all::<Request>(&merged).len(), 1);
        assert!(decode_all::<Request>(&merged)[0].is_err());
        // An endless frame overflows once, then decoding goes on.
        let mut long = std::vec![1u8; 3 * MAX_FRAME_LEN];
        long.push(0);
        long.extend_from_slice(&b);
        assert_eq!(
            decode_all::<Request>(&long),
            [Err(FrameError::Overflow), Ok(specimens()[3].clone())]
        );
        // Empty frames are skipped; a too-short frame is a CRC error.
        assert!(decode_all::<Request>(&[0, 0, 0]).is_empty());
        assert_eq!(decode_all::<Request>(&[2, 1, 0]), [Err(FrameError::Crc)]);
    }

    #[test]
    fn a_valid_crc_over_a_foreign_message_is_a_decode_error() {
        // A well-framed Response is not a Request.
        let r = Response {
            id: 1,
            reply: Reply::Refused(Refusal::Flash),
        };
        assert_eq!(decode_all::<Request>(&frame(&r)), [Err(FrameError::Decode)]);
    }

    #[test]
    fn digests_and_key_ids() {
        assert_eq!(
            image_digest(b"abc")[..4],
            [0xba, 0x78, 0x16, 0xbf] // SHA-256("abc") = ba7816bf...
        );
        let id = key_id(&crate::image::example_public_key());
        assert_eq!(
            id,
            image_digest(crate::image::example_public_key().as_bytes())[..8]
        );
    }
}
