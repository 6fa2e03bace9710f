//! SMP serial framing, as Zephyr's MCUmgr console transport and smpclient's
//! `SMPSerialTransport` speak it.
//!
//! A packet `P` becomes the frame `len (BE u16, = |P| + 2) ++ P ++ CRC16-XMODEM(P) (BE)`,
//! base64-encoded and cut into lines of at most [`LINE_LEN`] bytes: the first line starts
//! with `0x06 0x09`, each further one with `0x04 0x14`, and every line ends with `\n`.
//! Bytes outside lines (console output) are ignored; a damaged frame (bad base64, a
//! length beyond the buffer, a CRC mismatch) is an error, and the decoder waits for the
//! next start line.
//!
//! ```
//! use hwirl_core::wire::serial::{SerialDecoder, encode_frame};
//!
//! let packet = [0x0a, 0, 0, 1, 0, 0, 1, 0, 0xa0];
//! let mut wire = Vec::new();
//! encode_frame(&packet, &mut |line| {
//!     wire.extend_from_slice(line);
//!     Ok::<(), ()>(())
//! })
//! .unwrap();
//! assert_eq!(&wire[..2], &[0x06, 0x09]);
//! let mut decoder = SerialDecoder::new();
//! let mut got = None;
//! for &b in &wire {
//!     if let Some(frame) = decoder.push(b) {
//!         got = Some(frame.unwrap().to_vec());
//!     }
//! }
//! assert_eq!(got.as_deref(), Some(&packet[..]));
//! ```

use core::fmt;

use base64::Engine as _;
use base64::engine::general_purpose::STANDARD;

use super::smp::BUF_SIZE;

/// The start of a frame's first line.
pub const START: [u8; 2] = [0x06, 0x09];
/// The start of a frame's further lines.
pub const CONTINUE: [u8; 2] = [0x04, 0x14];
/// The longest line sent (delimiter, base64, newline), smp's default of 127.
pub const LINE_LEN: usize = 127;
/// Base64 characters per line: a multiple of 4 that fits [`LINE_LEN`].
const LINE_CHARS: usize = (LINE_LEN - 4) / 4 * 4;
/// Frame bytes per line.
const LINE_BYTES: usize = LINE_CHARS / 4 * 3;

/// The largest frame accepted: the length, a packet of up to [`BUF_SIZE`] - 4 bytes and
/// the CRC share the firmware's buffer, as smpclient expects.
pub const MAX_FRAME: usize = BUF_SIZE;

/// CRC16-XMODEM, the frame checksum.
const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_XMODEM);

/// Why received lines are not a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FrameError {
    /// Not base64, or base64 after the frame's end.
    Base64,
    /// The frame's length is below the CRC's two bytes, or its bytes do not match it.
    Length,
    /// The frame is longer than [`MAX_FRAME`]: the packet is over the receiver's buffer
    /// (answered with `MGMT_ERR_EMSGSIZE`, so the header it began with is kept).
    TooLong {
        /// The first [`HEADER_LEN`](super::smp::HEADER_LEN) bytes of the packet.
        header: [u8; super::smp::HEADER_LEN],
    },
    /// The CRC does not match.
    Crc,
    /// A line longer than a line may be.
    LineTooLong,
}

impl core::error::Error for FrameError {}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FrameError::Base64 => "SMP serial line is not base64",
            FrameError::Length => "SMP serial frame length out of range",
            FrameError::Crc => "SMP serial frame CRC mismatch",
            FrameError::LineTooLong => "SMP serial line too long",
            FrameError::TooLong { .. } => "SMP serial frame over the buffer",
        })
    }
}

/// Encode `packet` as a serial frame, calling `emit` with each line (delimiter, base64,
/// newline). Uses no buffer beyond one line.
///
/// # Errors
/// A packet longer than a frame holds ([`FrameError::Length`] through `Err(None)`), or
/// what `emit` returned (`Err(Some(e))`).
pub fn encode_frame<E>(
    packet: &[u8],
    emit: &mut dyn FnMut(&[u8]) -> Result<(), E>,
) -> Result<(), Option<E>> {
    let total = packet.len().saturating_add(2);
    if total.saturating_add(2) > MAX_FRAME {
        return Err(None);
    }
    let len = (total as u16).to_be_bytes();
    let crc = CRC16.checksum(packet).to_be_bytes();
    let mut bytes = len.iter().chain(packet).chain(crc.iter()).copied();
    let mut first = true;
    loop {
        let mut chunk = [0u8; LINE_BYTES];
        let mut n = 0usize;
        for (slot, b) in chunk.iter_mut().zip(bytes.by_ref()) {
            *slot = b;
            n = n.saturating_add(1);
        }
        if n == 0 {
            return Ok(());
        }
        let mut line = [0u8; LINE_LEN];
        let (delim, rest) = line.split_at_mut(2);
        delim.copy_from_slice(if first { &START } else { &CONTINUE });
        let written = STANDARD
            .encode_slice(chunk.get(..n).unwrap_or(&[]), rest)
            .map_err(|_| None)?;
        let end = written.saturating_add(2);
        if let Some(nl) = line.get_mut(end) {
            *nl = b'\n';
        }
        emit(line.get(..end.saturating_add(1)).unwrap_or(&[])).map_err(Some)?;
        first = false;
        if n < LINE_BYTES {
            return Ok(());
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum State {
    /// Outside a line; `0x06` or `0x04` seen (the first delimiter byte) or not.
    Idle { lead: Option<u8> },
    /// Inside a line of the current frame.
    Line,
    /// Inside a line that is being skipped (not ours, or after an error).
    Skip,
}

/// Turns serial bytes into SMP packets (see the module docs). Holds one frame
/// ([`MAX_FRAME`] bytes); never allocates, never panics, whatever the input.
#[derive(Clone, Debug)]
pub struct SerialDecoder {
    frame: [u8; MAX_FRAME],
    /// Decoded bytes of the frame so far.
    len: usize,
    /// Base64 characters waiting for a quad.
    quad: [u8; 4],
    quad_len: usize,
    /// Whether a frame is in progress (a start line was seen).
    open: bool,
    /// The padding ended the base64: nothing may follow in the frame.
    padded: bool,
    line_len: usize,
    state: State,
}

impl Default for SerialDecoder {
    fn default() -> Self {
        SerialDecoder::new()
    }
}

impl SerialDecoder {
    /// An empty decoder.
    pub const fn new() -> SerialDecoder {
        SerialDecoder {
            frame: [0; MAX_FRAME],
            len: 0,
            quad: [0; 4],
            quad_len: 0,
            open: false,
            padded: false,
            line_len: 0,
            state: State::Idle { lead: None },
        }
    }

    /// Forget a partly received frame.
    pub fn reset(&mut self) {
        self.len = 0;
        self.quad_len = 0;
        self.open = false;
        self.padded = false;
        self.line_len = 0;
        self.state = State::Idle { lead: None };
    }

    /// Drop the frame; skip the rest of the line unless it has ended.
    fn fail(&mut self, e: FrameError) -> Option<Result<&[u8], FrameError>> {
        let ended = self.state == State::Idle { lead: None };
        self.reset();
        if !ended {
            self.state = State::Skip;
        }
        Some(Err(e))
    }

    /// Feed one byte. At the end of the line that completes a frame, returns the packet
    /// (without length and CRC) or why the frame is damaged.
    pub fn push(&mut self, byte: u8) -> Option<Result<&[u8], FrameError>> {
        match self.state {
            State::Idle { lead: None } => {
                if byte == START[0] || byte == CONTINUE[0] {
                    self.state = State::Idle { lead: Some(byte) };
                } else if byte != b'\n' {
                    self.state = State::Skip;
                }
                None
            }
            State::Idle { lead: Some(lead) } => {
                if [lead, byte] == START {
                    self.reset();
                    self.open = true;
                    self.state = State::Line;
                } else if [lead, byte] == CONTINUE && self.open {
                    self.state = State::Line;
                } else {
                    self.state = if byte == b'\n' {
                        State::Idle { lead: None }
                    } else {
                        State::Skip
                    };
                }
                None
            }
            State::Skip => {
                if byte == b'\n' {
                    self.state = State::Idle { lead: None };
                }
                None
            }
            State::Line => self.line_byte(byte),
        }
    }

    fn line_byte(&mut self, byte: u8) -> Option<Result<&[u8], FrameError>> {
        if byte == b'\n' || byte == b'\r' {
            if byte == b'\r' {
                return None;
            }
            self.state = State::Idle { lead: None };
            self.line_len = 0;
            return self.frame_done();
        }
        self.line_len = self.line_len.saturating_add(1);
        if self.line_len > 4 * MAX_FRAME {
            return self.fail(FrameError::LineTooLong);
        }
        if self.padded {
            return self.fail(FrameError::Base64);
        }
        if let Some(slot) = self.quad.get_mut(self.quad_len) {
            *slot = byte;
            self.quad_len = self.quad_len.saturating_add(1);
        }
        if self.quad_len < 4 {
            return None;
        }
        self.quad_len = 0;
        let mut out = [0u8; 3];
        let Ok(n) = STANDARD.decode_slice(self.quad, &mut out) else {
            return self.fail(FrameError::Base64);
        };
        self.padded = n < 3;
        for &b in out.get(..n).unwrap_or(&[]) {
            let Some(slot) = self.frame.get_mut(self.len) else {
                return self.too_long();
            };
            *slot = b;
            self.len = self.len.saturating_add(1);
        }
        None
    }

    /// A frame over [`MAX_FRAME`]: [`FrameError::TooLong`] with the packet's header when
    /// it has arrived (else [`FrameError::Length`]); the rest of the frame is skipped.
    fn too_long(&mut self) -> Option<Result<&[u8], FrameError>> {
        // Only bytes this frame decoded (the buffer past `len` holds an older frame's).
        let header = self
            .frame
            .get(..self.len)
            .and_then(|f| f.get(2..2 + super::smp::HEADER_LEN))
            .and_then(|h| h.try_into().ok());
        match header {
            Some(header) => self.fail(FrameError::TooLong { header }),
            None => self.fail(FrameError::Length),
        }
    }

    /// At a line's end: the packet if the frame is complete.
    fn frame_done(&mut self) -> Option<Result<&[u8], FrameError>> {
        if self.quad_len != 0 {
            return self.fail(FrameError::Base64);
        }
        let [a, b] = match self.frame.get(..2) {
            Some(&[a, b]) => [a, b],
            _ => return None,
        };
        let want = usize::from(u16::from_be_bytes([a, b]));
        if want.saturating_add(2) > MAX_FRAME {
            return self.too_long();
        }
        if want < 2 {
            return self.fail(FrameError::Length);
        }
        let have = self.len.saturating_sub(2);
        if have < want {
            return None;
        }
        if have > want {
            return self.fail(FrameError::Length);
        }
        let end = self.len;
        self.len = 0;
        self.open = false;
        self.padded = false;
        let packet_end = end.saturating_sub(2);
        let (Some(packet), Some(&[c0, c1])) = (
            self.frame.get(2..packet_end),
            self.frame.get(packet_end..end),
        ) else {
            return self.fail(FrameError::Length);
        };
        if CRC16.checksum(packet) != u16::from_be_bytes([c0, c1]) {
            return self.fail(FrameError::Crc);
        }
        self.frame.get(2..packet_end).map(Ok)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    fn wire(packet: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        encode_frame(packet, &mut |l: &[u8]| {
            assert!(l.len() <= LINE_LEN);
            out.extend_from_slice(l);
            Ok::<(), ()>(())
        })
        .unwrap();
        out
    }

    fn decode_all(bytes: &[u8]) -> Vec<Result<Vec<u8>, FrameError>> {
        let mut d = SerialDecoder::new();
        bytes
            .iter()
            .filter_map(|&b| d.push(b).map(|r| r.map(<[u8]>::to_vec)))
            .collect()
    }

    /// smp 4.3's `packet.encode(b"Hello, world!")` (its docstring).
    #[test]
    fn matches_the_smp_reference_encoding() {
        assert_eq!(wire(b"Hello, world!"), b"\x06\tAA9IZWxsbywgd29ybGQhet4=\n");
        assert_eq!(
            decode_all(b"\x06\tAA9IZWxsbywgd29ybGQhet4=\n"),
            [Ok(b"Hello, world!".to_vec())]
        );
    }

    #[test]
    fn long_packets_span_lines_and_noise_is_skipped() {
        let packet: Vec<u8> = (0..1500u32).map(|i| (i * 7) as u8).collect();
        let w = wire(&packet);
        assert!(w.iter().filter(|&&b| b == b'\n').count() > 10);
        let mut stream = b"boot log line\n\x06junk\n".to_vec();
        stream.extend_from_slice(&w);
        stream.extend_from_slice(b"more console output\n");
        stream.extend_from_slice(&w);
        assert_eq!(decode_all(&stream), [Ok(packet.clone()), Ok(packet)]);
    }

    #[test]
    fn damage_is_an_error_and_the_next_frame_decodes() {
        let a = wire(b"first packet");
        let b = wire(b"second");
        let mut bad = a.clone();
        bad[6] = if bad[6] == b'A' { b'B' } else { b'A' };
        bad.extend_from_slice(&b);
        let got = decode_all(&bad);
        assert_eq!(got.last(), Some(&Ok(b"second".to_vec())));
        assert!(got[0].is_err());
        assert!(decode_all(b"\x06\t!!!!\n").first().unwrap().is_err());
        // A length beyond the buffer.
        assert_eq!(decode_all(b"\x06\t//8=\n"), [Err(FrameError::Length)]);
        // A frame that declares more than the buffer, with its packet header: too long,
        // with the header to answer EMSGSIZE to; its continuation lines are skipped.
        let header = [2u8, 0, 0x10, 0, 0, 1, 7, 1];
        let mut start = std::vec![0x0f, 0xff];
        start.extend_from_slice(&header);
        let mut line = std::vec![0x06, 0x09];
        let b64 = |bytes: &[u8]| {
            let mut out = [0u8; 32];
            let n = STANDARD.encode_slice(bytes, &mut out).unwrap();
            out[..n].to_vec()
        };
        line.extend_from_slice(&b64(&start[..9]));
        let mut lines = line.clone();
        lines.push(b'\n');
        lines.extend_from_slice(b"\x04\x14AAAA\n");
        // 9 bytes decode to 12 base64 characters: the header lacks its last byte.
        assert_eq!(decode_all(&lines), [Err(FrameError::Length)]);
        let mut line = std::vec![0x06, 0x09];
        start.push(0);
        start.push(0);
        line.extend_from_slice(&b64(&start));
        line.extend_from_slice(b"\n\x04\x14AAAA\n");
        assert_eq!(decode_all(&line), [Err(FrameError::TooLong { header })]);
        // Too long to encode.
        assert!(encode_frame(&[0; MAX_FRAME], &mut |_| Ok::<(), ()>(())).is_err());
    }
}
