//! SMP packets: the 8-byte header and the CBOR bodies of the commands hwirl speaks, both
//! ways (the firmware decodes requests and encodes responses, `hwirl flash` the reverse).
//!
//! ```text
//! | op (res:3 ver:2 op:3) | flags | length (BE u16) | group (BE u16) | seq | id | CBOR map ... |
//! ```
//!
//! | group | id | request | response |
//! | --- | --- | --- | --- |
//! | OS 0 | 0 echo | `{d: text}` | `{r: text}` |
//! | OS 0 | 5 reset | `{}` | `{}`, then the device resets |
//! | OS 0 | 6 MCUmgr parameters (read) | `{}` | `{buf_size, buf_count}` |
//! | OS 0 | 8 bootloader information (read) | `{query?}` | `{bootloader}`; with `query: "mode"`: `{mode, no-downgrade?}` |
//! | image 1 | 0 state (read) | `{}` | `{images: [{slot, version, hash, bootable, pending, confirmed, active, permanent}]}` |
//! | image 1 | 0 state (write) | `{hash?, confirm?}` | as read |
//! | image 1 | 1 upload | `{off, data, len? image? sha? upgrade?}` (len, sha at off 0) | `{off, match?}` |
//! | image 1 | 5 erase | `{slot?}` | `{}` |
//! | statistics 2 | 0 group data (read) | `{name}` | `{name, fields: {field: value}}` ([`stats`]) |
//! | statistics 2 | 1 list of groups (read) | `{}` | `{stat_list: [name]}` |
//! | file 8 | 0 download (read) | `{off, name}` | `{off, data, len?}` (len at off 0) ([`file`](mod@file)) |
//! | file 8 | 0 upload (write) | `{off, name, data, len?}` | refused: read-only ([`file`](mod@file)) |
//! | file 8 | 1 status (read) | `{name}` | `{len}` |
//!
//! An error is answered `{rc, rsn}`: an `MGMT_ERR` code ([`rc`]) and a one-line reason
//! (smpclient reads it as its `ErrorV1`); the file group's errors are its own codes, as
//! Zephyr answers them ([`file`](mod@file): `{err: {group, rc}}` to v2). Decoding never panics and never allocates:
//! text and byte fields borrow from the packet, unknown keys are skipped, and a field of
//! the wrong type is an error.

use core::fmt::{self, Write as _};

use minicbor::data::Type;
use minicbor::encode::write::Cursor;
use minicbor::{Decoder, Encoder};

use super::{DIGEST_LEN, Digest};

/// Size of the SMP header.
pub const HEADER_LEN: usize = 8;

/// The UDP port SMP servers listen on (smpclient's default).
pub const UDP_PORT: u16 = 1337;

/// The UDP payload of a 1,500-byte MTU over IPv4 (1500 - 20 - 8): the largest datagram that
/// is not fragmented, what smpclient sends (and the largest answer the firmware sends).
pub const UDP_PAYLOAD: usize = 1472;

/// The firmware's reassembly buffer for one SMP packet (header and body), as its
/// MCUmgr parameters report it (`buf_size`). A serial client sends packets of at most
/// `BUF_SIZE - 4` bytes (the serial frame's length and CRC share the buffer); a UDP
/// client at most its MTU's payload, 1472 bytes.
pub const BUF_SIZE: usize = 2048;

/// How many packets the firmware buffers (`buf_count`): one, it answers each in turn.
pub const BUF_COUNT: u32 = 1;

/// Largest version string in an image state (`255.255.65535.4294967295`).
pub const VERSION_LEN: usize = 24;

/// Largest error reason (`rsn`) a response carries.
pub const REASON_LEN: usize = 96;

/// Largest echo text (what fits a packet of [`BUF_SIZE`]).
pub const ECHO_LEN: usize = BUF_SIZE - 32;

/// The SMP operation of a packet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Op {
    /// A read request.
    Read,
    /// The answer to a read.
    ReadRsp,
    /// A write request.
    Write,
    /// The answer to a write.
    WriteRsp,
}

impl Op {
    const fn bits(self) -> u8 {
        match self {
            Op::Read => 0,
            Op::ReadRsp => 1,
            Op::Write => 2,
            Op::WriteRsp => 3,
        }
    }

    /// Whether this is an answer (read or write response): a server never answers one.
    pub const fn is_response(self) -> bool {
        matches!(self, Op::ReadRsp | Op::WriteRsp)
    }

    /// The answer's operation.
    pub const fn response(self) -> Op {
        match self {
            Op::Read | Op::ReadRsp => Op::ReadRsp,
            Op::Write | Op::WriteRsp => Op::WriteRsp,
        }
    }
}

/// The management groups hwirl implements.
pub mod group {
    /// OS management: echo, reset, MCUmgr parameters.
    pub const OS: u16 = 0;
    /// Image management: state, upload, erase.
    pub const IMAGE: u16 = 1;
    /// Statistics management: list the groups, read one ([`super::stats`]).
    pub const STATISTICS: u16 = 2;
    /// File management: the recorded drive ([`super::file`]).
    pub const FILE: u16 = 8;
}

/// Command ids of the OS group.
pub mod os {
    /// Echo a text.
    pub const ECHO: u8 = 0;
    /// Reset the device.
    pub const RESET: u8 = 5;
    /// Read the MCUmgr parameters (buffer size and count).
    pub const PARAMS: u8 = 6;
    /// Read the bootloader information (its name, or with a query its mode).
    pub const BOOTLOADER_INFO: u8 = 8;
}

/// MCUboot's modes as the bootloader information's `mode` reports them (Zephyr's
/// `MCUBOOT_MODE_*`).
pub mod mcuboot_mode {
    /// Both slots run in place; the highest version boots; a test image that is not
    /// confirmed reverts: how hwirl's firmware boots.
    pub const DIRECT_XIP_WITH_REVERT: i32 = 5;
}

/// Command ids of the image group.
pub mod image {
    /// Read (or write: test, confirm) the image states.
    pub const STATE: u8 = 0;
    /// Upload an image chunk.
    pub const UPLOAD: u8 = 1;
    /// Erase the secondary slot.
    pub const ERASE: u8 = 5;
}

/// `MGMT_ERR` codes (the `rc` of an error response).
pub mod rc {
    /// Unknown error.
    pub const EUNKNOWN: u16 = 1;
    /// Out of memory: the answer does not fit.
    pub const ENOMEM: u16 = 2;
    /// A bad value in the request.
    pub const EINVAL: u16 = 3;
    /// Timed out.
    pub const ETIMEOUT: u16 = 4;
    /// No such entry (e.g. no image with the given hash).
    pub const ENOENT: u16 = 5;
    /// The state does not allow the request.
    pub const EBADSTATE: u16 = 6;
    /// The packet is too large.
    pub const EMSGSIZE: u16 = 7;
    /// The command is not supported.
    pub const ENOTSUP: u16 = 8;
    /// Corrupt data (a digest mismatch).
    pub const ECORRUPT: u16 = 9;
    /// Busy: another client's upload is in progress.
    pub const EBUSY: u16 = 10;
    /// Access denied (an image that fails validation, or a rollback).
    pub const EACCESSDENIED: u16 = 11;
}

/// The SMP header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// The operation.
    pub op: Op,
    /// The SMP version: 0 (v1) or 1 (v2); answers repeat the request's.
    pub version: u8,
    /// Flags (unused, 0).
    pub flags: u8,
    /// Length of the CBOR body in bytes.
    pub len: u16,
    /// The management group.
    pub group: u16,
    /// Sequence number, echoed by the answer.
    pub seq: u8,
    /// The command id within the group.
    pub id: u8,
}

impl Header {
    /// Decode the first [`HEADER_LEN`] bytes of `bytes`.
    ///
    /// # Errors
    /// Fewer than 8 bytes.
    pub fn decode(bytes: &[u8]) -> Result<Header, SmpError> {
        let b: &[u8; HEADER_LEN] = bytes
            .get(..HEADER_LEN)
            .and_then(|h| h.try_into().ok())
            .ok_or(SmpError::Header)?;
        let [first, flags, l0, l1, g0, g1, seq, id] = *b;
        let op = match first & 0b111 {
            0 => Op::Read,
            1 => Op::ReadRsp,
            2 => Op::Write,
            3 => Op::WriteRsp,
            _ => return Err(SmpError::Header),
        };
        Ok(Header {
            op,
            version: (first >> 3) & 0b11,
            flags,
            len: u16::from_be_bytes([l0, l1]),
            group: u16::from_be_bytes([g0, g1]),
            seq,
            id,
        })
    }

    /// The header's bytes.
    pub fn encode(&self) -> [u8; HEADER_LEN] {
        let [l0, l1] = self.len.to_be_bytes();
        let [g0, g1] = self.group.to_be_bytes();
        [
            ((self.version & 0b11) << 3) | self.op.bits(),
            self.flags,
            l0,
            l1,
            g0,
            g1,
            self.seq,
            self.id,
        ]
    }
}

/// Why bytes are not an SMP packet hwirl understands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SmpError {
    /// Fewer than 8 header bytes, or a reserved operation.
    Header,
    /// The header's length does not match the bytes that followed.
    Length,
    /// The body is not the CBOR map the command needs (or a field has the wrong type).
    Cbor,
    /// A required field is missing.
    Missing(&'static str),
    /// A command hwirl does not implement.
    Unsupported {
        /// The group.
        group: u16,
        /// The command id.
        id: u8,
    },
    /// The packet does not fit the buffer.
    TooLong,
}

impl SmpError {
    /// The `MGMT_ERR` code an answer to this error carries.
    pub const fn rc(self) -> u16 {
        match self {
            SmpError::Unsupported { .. } => rc::ENOTSUP,
            SmpError::TooLong => rc::EMSGSIZE,
            _ => rc::EINVAL,
        }
    }
}

impl core::error::Error for SmpError {}

impl fmt::Display for SmpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SmpError::Header => f.write_str("not an SMP header"),
            SmpError::Length => f.write_str("SMP length does not match the packet"),
            SmpError::Cbor => f.write_str("SMP body is not the expected CBOR map"),
            SmpError::Missing(field) => write!(f, "SMP request lacks the field `{field}`"),
            SmpError::Unsupported { group, id } => {
                write!(f, "unsupported SMP command (group {group}, id {id})")
            }
            SmpError::TooLong => f.write_str("SMP packet too long"),
        }
    }
}

impl<E> From<minicbor::encode::Error<E>> for SmpError {
    fn from(_: minicbor::encode::Error<E>) -> Self {
        SmpError::TooLong
    }
}

impl From<minicbor::decode::Error> for SmpError {
    fn from(_: minicbor::decode::Error) -> Self {
        SmpError::Cbor
    }
}

pub mod file;
mod request;
mod response;
pub mod stats;
pub use request::{Request, Upload};
pub use response::{ImageState, ImageStates, Response};

/// A `heapless::String` that keeps what fits and drops the rest (a truncated reason).
struct Reason(heapless::String<REASON_LEN>);

impl fmt::Write for Reason {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        for c in s.chars() {
            if self.0.push(c).is_err() {
                break;
            }
        }
        Ok(())
    }
}

/// The header of `packet` and its body, checked against the header's length.
fn split(packet: &[u8]) -> Result<(Header, &[u8]), SmpError> {
    let header = Header::decode(packet)?;
    let body = packet.get(HEADER_LEN..).ok_or(SmpError::Header)?;
    if body.len() != usize::from(header.len) {
        return Err(SmpError::Length);
    }
    Ok((header, body))
}

/// Encode a packet: the header (its length filled in after the body) and the body.
fn packet<F>(
    op: Op,
    version: u8,
    group: u16,
    seq: u8,
    id: u8,
    out: &mut [u8],
    body: F,
) -> Result<usize, SmpError>
where
    F: FnOnce(
        &mut Encoder<Cursor<&mut [u8]>>,
    ) -> Result<(), minicbor::encode::Error<minicbor::encode::write::EndOfSlice>>,
{
    let (head, rest) = out
        .split_at_mut_checked(HEADER_LEN)
        .ok_or(SmpError::TooLong)?;
    let mut e = Encoder::new(Cursor::new(rest));
    body(&mut e)?;
    let n = e.writer().position();
    let header = Header {
        op,
        version,
        flags: 0,
        len: u16::try_from(n).map_err(|_| SmpError::TooLong)?,
        group,
        seq,
        id,
    };
    head.copy_from_slice(&header.encode());
    Ok(n.saturating_add(HEADER_LEN))
}

/// Call `f` with each key of a definite CBOR map (the whole body).
fn fields<'b, F>(d: &mut Decoder<'b>, mut f: F) -> Result<(), SmpError>
where
    F: FnMut(&'b str, &mut Decoder<'b>) -> Result<(), minicbor::decode::Error>,
{
    if d.input().is_empty() {
        // An empty body is an empty map (some clients send none).
        return Ok(());
    }
    let n = d.map()?;
    let mut seen = 0u64;
    loop {
        match n {
            Some(n) if seen >= n => break,
            None if d.datatype()? == Type::Break => {
                d.skip().ok();
                break;
            }
            _ => {}
        }
        let key = d.str()?;
        f(key, d)?;
        seen = seen.saturating_add(1);
    }
    if d.position() != d.input().len() {
        return Err(SmpError::Cbor);
    }
    Ok(())
}

fn skip_fields(d: &mut Decoder<'_>) -> Result<(), SmpError> {
    fields(d, |_, d| d.skip())
}

fn digest(d: &mut Decoder<'_>) -> Result<Digest, minicbor::decode::Error> {
    let b = d.bytes()?;
    b.try_into()
        .map_err(|_| minicbor::decode::Error::message("a hash is 32 bytes"))
}

fn image_states(d: &mut Decoder<'_>) -> Result<ImageStates, minicbor::decode::Error> {
    let n = d
        .array()?
        .ok_or_else(|| minicbor::decode::Error::message("indefinite array"))?;
    let mut states = ImageStates::new();
    for _ in 0..n {
        let mut s = ImageState {
            slot: 0,
            version: heapless::String::new(),
            hash: [0; DIGEST_LEN],
            bootable: false,
            pending: false,
            confirmed: false,
            active: false,
            permanent: false,
        };
        let m = d
            .map()?
            .ok_or_else(|| minicbor::decode::Error::message("indefinite map"))?;
        for _ in 0..m {
            match d.str()? {
                "slot" => s.slot = d.u8()?,
                "version" => {
                    s.version = heapless::String::try_from(d.str()?)
                        .map_err(|_| minicbor::decode::Error::message("version too long"))?;
                }
                "hash" => s.hash = digest(d)?,
                "bootable" => s.bootable = d.bool()?,
                "pending" => s.pending = d.bool()?,
                "confirmed" => s.confirmed = d.bool()?,
                "active" => s.active = d.bool()?,
                "permanent" => s.permanent = d.bool()?,
                _ => d.skip()?,
            }
        }
        states
            .push(s)
            .map_err(|_| minicbor::decode::Error::message("more than two slots"))?;
    }
    Ok(states)
}

/// The `rc` of a v2 error `{group, rc}`.
fn v2_error(d: &mut Decoder<'_>) -> Result<u16, minicbor::decode::Error> {
    let m = d
        .map()?
        .ok_or_else(|| minicbor::decode::Error::message("indefinite map"))?;
    let mut code = 0;
    for _ in 0..m {
        match d.str()? {
            "rc" => code = d.u16()?,
            _ => d.skip()?,
        }
    }
    Ok(code)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(r: Request<'_>) {
        let mut buf = [0u8; BUF_SIZE];
        let n = r.encode(7, &mut buf).unwrap();
        let (h, back) = Request::decode(&buf[..n]).unwrap();
        assert_eq!(back, r);
        assert_eq!((h.seq, h.version), (7, 1));
    }

    #[test]
    fn every_request_round_trips() {
        round_trip(Request::Echo { d: "hello" });
        round_trip(Request::Reset);
        round_trip(Request::Params);
        round_trip(Request::StateRead);
        round_trip(Request::StateWrite {
            hash: Some([3; 32]),
            confirm: false,
        });
        round_trip(Request::StateWrite {
            hash: None,
            confirm: true,
        });
        round_trip(Request::Upload(Upload {
            image: 0,
            off: 0,
            data: &[1, 2, 3],
            len: Some(1680),
            sha: Some([9; 32]),
            upgrade: false,
        }));
        round_trip(Request::Upload(Upload {
            image: 0,
            off: 512,
            data: &[0; 900],
            len: None,
            sha: None,
            upgrade: false,
        }));
        round_trip(Request::Erase { slot: Some(1) });
        round_trip(Request::BootloaderInfo { query: None });
        round_trip(Request::BootloaderInfo {
            query: Some("mode"),
        });
        round_trip(Request::StatList);
        round_trip(Request::StatGroup { name: "drive" });
    }

    /// Bytes as smpclient 7.3 sends them (header, then cbor2's map), checked by hand.
    #[test]
    fn smpclient_packets_decode() {
        // MCUmgr parameters read: op 0, v2 (0x08), length 1, group 0, seq 0, id 6, {}.
        let params = [0x08, 0, 0, 1, 0, 0, 0, 6, 0xa0];
        assert_eq!(Request::decode(&params).unwrap().1, Request::Params);
        // echo {"d": "hi"}
        let echo = [
            0x0a, 0, 0, 6, 0, 0, 1, 0, 0xa1, 0x61, b'd', 0x62, b'h', b'i',
        ];
        let (h, r) = Request::decode(&echo).unwrap();
        assert_eq!((h.op, h.seq), (Op::Write, 1));
        assert_eq!(r, Request::Echo { d: "hi" });
        // A wrong length, a wrong type, an unknown command.
        assert_eq!(Request::decode(&echo[..13]).unwrap_err(), SmpError::Length);
        let mut bad = echo;
        bad[11] = 0x42; // bytes, not text
        assert!(Request::decode(&bad).is_err());
        let settings = [0x00, 0, 0, 1, 0, 3, 0, 0, 0xa0];
        assert_eq!(
            Request::decode(&settings).unwrap_err(),
            SmpError::Unsupported { group: 3, id: 0 }
        );
    }

    #[test]
    fn responses_round_trip_and_errors_carry_a_reason() {
        let h = Header {
            op: Op::Write,
            version: 1,
            flags: 0,
            len: 0,
            group: group::IMAGE,
            seq: 4,
            id: image::UPLOAD,
        };
        let mut buf = [0u8; 512];
        for r in [
            Response::Upload {
                off: 1680,
                matched: Some(true),
            },
            Response::error(rc::EACCESSDENIED, "image signature does not verify"),
        ] {
            let n = r.encode(&h, &mut buf).unwrap();
            let (back_h, back) = Response::decode(&buf[..n]).unwrap();
            assert_eq!(back, r);
            assert_eq!((back_h.op, back_h.seq), (Op::WriteRsp, 4));
        }
        let mut states = ImageStates::new();
        states
            .push(ImageState {
                slot: 0,
                version: heapless::String::try_from("0.0.0.2").unwrap(),
                hash: [5; 32],
                bootable: true,
                pending: false,
                confirmed: true,
                active: true,
                permanent: false,
            })
            .unwrap();
        let h = Header {
            op: Op::Read,
            id: image::STATE,
            ..h
        };
        let r = Response::States(states);
        let n = r.encode(&h, &mut buf).unwrap();
        assert_eq!(Response::decode(&buf[..n]).unwrap().1, r);
        // A long reason is cut, not refused.
        let long = Response::error(rc::EINVAL, "x".repeat(500).as_str());
        let Response::Error { rsn, .. } = long else {
            panic!()
        };
        assert_eq!(rsn.len(), REASON_LEN);
    }
}
