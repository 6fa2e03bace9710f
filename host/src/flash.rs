//! `hwirl flash`: send an image to a vehicle's firmware over the flashing protocol of
//! [`hwirl_core::wire`] (the one definition the firmware uses too), and report what it
//! booted.
//!
//! The client says hello (protocol version and schema hash; a mismatched firmware is
//! refused with a clear error either way), begins the update with the image's length and
//! SHA-256 (the firmware answers where to continue, so an interrupted update resumes),
//! sends chunks from there and finishes; the firmware validates, commits, boots,
//! self-tests and confirms the image before it answers.
//!
//! Every request waits for the answer with its id. A lost, damaged or NAKed exchange is
//! sent again after a backoff that doubles up to [`FlashOptions::max_backoff`]; chunks
//! shrink on failures (down to [`MIN_CHUNK`]) and grow back after a run of successes, so
//! a noisy link still gets through. After [`FlashOptions::retries`] consecutive failures
//! the flash gives up with a [`FlashError::Timeout`].
//!
//! The simulator listens on loopback TCP only (`hwirl-fw serve`), and so does this client.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use hwirl_core::wire::{
    Boot, CHUNK_LEN, Command, FrameDecoder, Info, MAX_FRAME_LEN, NakReason, PROTOCOL_VERSION,
    Refusal, Reply, Request, Response, SCHEMA_HASH, UNKNOWN_ID, encode_frame, image_digest,
};

/// Smallest chunk the client shrinks to on a noisy link.
pub const MIN_CHUNK: usize = 32;

/// Successes in a row after which the chunk size doubles again.
const GROW_AFTER: u32 = 8;

/// How the client retries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FlashOptions {
    /// How long to wait for an answer.
    pub timeout: Duration,
    /// The first pause before a retransmission; it doubles on each consecutive failure.
    pub backoff: Duration,
    /// The largest pause.
    pub max_backoff: Duration,
    /// Consecutive failed exchanges before giving up.
    pub retries: u32,
    /// The first chunk size (at most [`CHUNK_LEN`]).
    pub chunk: usize,
}

impl Default for FlashOptions {
    fn default() -> Self {
        FlashOptions {
            timeout: Duration::from_millis(250),
            backoff: Duration::from_millis(5),
            max_backoff: Duration::from_millis(500),
            retries: 24,
            chunk: CHUNK_LEN,
        }
    }
}

/// What happened.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FlashReport {
    /// The firmware's hello answer (before the update).
    pub info: Info,
    /// Where the update started: 0, or the offset an interrupted update had reached.
    pub resumed_at: u32,
    /// Exchanges sent again (lost, damaged or NAKed).
    pub retransmissions: u32,
    /// What the firmware booted after the update.
    pub booted: Boot,
}

/// Why flashing failed.
#[derive(Debug, thiserror::Error)]
pub enum FlashError {
    /// Not a loopback address.
    #[error(
        "{0}: only loopback addresses are allowed (the simulator listens on 127.0.0.0/8 or ::1)"
    )]
    NotLoopback(SocketAddr),
    /// The connection failed.
    #[error("cannot connect to the firmware at {addr}: {source}")]
    Connect {
        /// The address.
        addr: SocketAddr,
        /// The error.
        source: io::Error,
    },
    /// The link failed.
    #[error("serial link: {0}")]
    Io(#[from] io::Error),
    /// No answer after the retries.
    #[error("no answer from the firmware to {what} after {tries} tries")]
    Timeout {
        /// The request.
        what: &'static str,
        /// How often it was sent.
        tries: u32,
    },
    /// The firmware refused.
    #[error("the firmware refused {what}: {refusal}")]
    Refused {
        /// The request.
        what: &'static str,
        /// Why.
        refusal: Refusal,
    },
    /// The firmware speaks another protocol.
    #[error(
        "protocol mismatch: the firmware speaks version {version} (schema {schema:016x}), \
         this host version {PROTOCOL_VERSION} (schema {SCHEMA_HASH:016x})"
    )]
    Mismatch {
        /// The firmware's version.
        version: u16,
        /// The firmware's schema hash.
        schema: u64,
    },
    /// An answer that does not fit the request.
    #[error("unexpected answer to {what}: {reply:?}")]
    Unexpected {
        /// The request.
        what: &'static str,
        /// The answer.
        reply: Box<Reply>,
    },
    /// The image does not fit the protocol.
    #[error("image of {0} bytes is too long to flash")]
    TooLong(usize),
}

/// Progress of the chunks: bytes acknowledged and the image length.
pub type Progress<'a> = &'a mut dyn FnMut(u64, u64);

struct Client {
    stream: TcpStream,
    decoder: FrameDecoder,
    id: u16,
    options: FlashOptions,
    retransmissions: u32,
}

/// The answer to one send, if any came.
enum Answer {
    Reply(Reply),
    BadFrame,
    Nothing,
}

impl Client {
    fn connect(addr: SocketAddr, options: FlashOptions) -> Result<Client, FlashError> {
        if !addr.ip().is_loopback() {
            return Err(FlashError::NotLoopback(addr));
        }
        let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(5))
            .map_err(|source| FlashError::Connect { addr, source })?;
        stream.set_nodelay(true)?;
        stream.set_read_timeout(Some(Duration::from_millis(2)))?;
        Ok(Client {
            stream,
            decoder: FrameDecoder::new(),
            id: 0,
            options,
            retransmissions: 0,
        })
    }

    /// Send `command` once under a new id and wait for its answer.
    fn send(&mut self, command: &Command) -> Result<Answer, FlashError> {
        self.id = self.id.wrapping_add(1) % UNKNOWN_ID;
        let request = Request {
            id: self.id,
            command: command.clone(),
        };
        let mut frame = [0u8; MAX_FRAME_LEN];
        let n =
            encode_frame(&request, &mut frame).map_err(|_| FlashError::TooLong(MAX_FRAME_LEN))?;
        self.stream.write_all(&frame[..n])?;
        let deadline = Instant::now() + self.options.timeout;
        let mut buf = [0u8; 512];
        while Instant::now() < deadline {
            let got = match self.stream.read(&mut buf) {
                Ok(0) => return Err(io::Error::from(io::ErrorKind::ConnectionAborted).into()),
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
                {
                    0
                }
                Err(e) => return Err(e.into()),
            };
            for &b in &buf[..got] {
                match self.decoder.push::<Response>(b) {
                    Some(Ok(r)) if r.id == self.id => return Ok(Answer::Reply(r.reply)),
                    Some(Ok(Response {
                        id: UNKNOWN_ID,
                        reply:
                            Reply::Nak {
                                reason: NakReason::BadFrame,
                                ..
                            },
                    })) => return Ok(Answer::BadFrame),
                    // Late answers to earlier ids, and damaged frames: ignored.
                    _ => {}
                }
            }
        }
        Ok(Answer::Nothing)
    }

    /// The pause before the `failures`-th consecutive retransmission.
    fn backoff(&self, failures: u32) -> Duration {
        let factor = 1u32 << failures.min(16);
        (self.options.backoff * factor).min(self.options.max_backoff)
    }

    /// Send `command` until it is answered.
    fn exchange(&mut self, what: &'static str, command: &Command) -> Result<Reply, FlashError> {
        let mut failures = 0;
        loop {
            match self.send(command)? {
                Answer::Reply(r) => return Ok(r),
                Answer::BadFrame | Answer::Nothing => {
                    failures += 1;
                    if failures > self.options.retries {
                        return Err(FlashError::Timeout {
                            what,
                            tries: failures,
                        });
                    }
                    self.retransmissions += 1;
                    std::thread::sleep(self.backoff(failures));
                }
            }
        }
    }
}

/// Flash `image` to the firmware at `addr`.
///
/// # Errors
/// See [`FlashError`]: connection, timeouts after the retries, refusals (with the
/// firmware's reason), a protocol mismatch.
pub fn flash(
    addr: SocketAddr,
    image: &[u8],
    options: &FlashOptions,
    progress: Progress<'_>,
) -> Result<FlashReport, FlashError> {
    let len = u32::try_from(image.len()).map_err(|_| FlashError::TooLong(image.len()))?;
    let mut c = Client::connect(addr, *options)?;
    let info = match c.exchange("hello", &Command::hello())? {
        Reply::Info(info) if info.version == PROTOCOL_VERSION && info.schema == SCHEMA_HASH => info,
        Reply::Info(info) => {
            return Err(FlashError::Mismatch {
                version: info.version,
                schema: info.schema,
            });
        }
        Reply::Refused(refusal) => {
            return Err(FlashError::Refused {
                what: "hello",
                refusal,
            });
        }
        reply => {
            return Err(FlashError::Unexpected {
                what: "hello",
                reply: Box::new(reply),
            });
        }
    };
    let begin = Command::Begin {
        len,
        digest: image_digest(image),
    };
    let resumed_at = match c.exchange("begin", &begin)? {
        Reply::Ack { next } if next <= len => next,
        Reply::Refused(refusal) => {
            return Err(FlashError::Refused {
                what: "begin",
                refusal,
            });
        }
        reply => {
            return Err(FlashError::Unexpected {
                what: "begin",
                reply: Box::new(reply),
            });
        }
    };
    let write_size = (info.write_size as usize).clamp(1, MIN_CHUNK);
    let mut offset = resumed_at;
    progress(u64::from(offset), u64::from(len));
    loop {
        send_chunks(&mut c, image, offset, write_size, progress)?;
        match c.exchange("finish", &Command::Finish)? {
            Reply::Booted(booted) => {
                return Ok(FlashReport {
                    info,
                    resumed_at,
                    retransmissions: c.retransmissions,
                    booted,
                });
            }
            // The firmware is missing bytes: send from where it says.
            Reply::Nak { next, .. } if next < len => offset = next,
            Reply::Refused(refusal) => {
                return Err(FlashError::Refused {
                    what: "finish",
                    refusal,
                });
            }
            reply => {
                return Err(FlashError::Unexpected {
                    what: "finish",
                    reply: Box::new(reply),
                });
            }
        }
    }
}

/// Send the chunks from `offset` to the end.
fn send_chunks(
    c: &mut Client,
    image: &[u8],
    mut offset: u32,
    write_size: usize,
    progress: Progress<'_>,
) -> Result<(), FlashError> {
    let len = image.len() as u32;
    let mut chunk = c.options.chunk.clamp(MIN_CHUNK, CHUNK_LEN);
    let (mut failures, mut streak) = (0u32, 0u32);
    while offset < len {
        // Whole words, except for the image's last bytes.
        let size = chunk / write_size * write_size;
        let end = (offset as usize + size).min(image.len());
        let data = heapless::Vec::from_slice(&image[offset as usize..end])
            .map_err(|_| FlashError::TooLong(image.len()))?;
        let answer = c.send(&Command::Chunk { offset, data })?;
        match answer {
            Answer::Reply(Reply::Ack { next }) if next > offset && next <= len => {
                offset = next;
                failures = 0;
                streak += 1;
                if streak >= GROW_AFTER {
                    chunk = (chunk * 2).min(CHUNK_LEN);
                    streak = 0;
                }
                progress(u64::from(offset), u64::from(len));
                continue;
            }
            Answer::Reply(Reply::Nak {
                reason: NakReason::OutOfOrder | NakReason::Misaligned,
                next,
            }) if next <= len => offset = next,
            Answer::Reply(Reply::Refused(refusal)) => {
                return Err(FlashError::Refused {
                    what: "a chunk",
                    refusal,
                });
            }
            Answer::Reply(Reply::Ack { .. } | Reply::Nak { .. })
            | Answer::BadFrame
            | Answer::Nothing => {}
            Answer::Reply(reply) => {
                return Err(FlashError::Unexpected {
                    what: "a chunk",
                    reply: Box::new(reply),
                });
            }
        }
        // No progress: back off, shrink the chunk, send again.
        failures += 1;
        streak = 0;
        if failures > c.options.retries {
            return Err(FlashError::Timeout {
                what: "a chunk",
                tries: failures,
            });
        }
        c.retransmissions += 1;
        chunk = (chunk / 2).max(MIN_CHUNK);
        std::thread::sleep(c.backoff(failures));
    }
    Ok(())
}
