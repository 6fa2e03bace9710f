//! The flashing client (`hwirl flash`): an SMP (MCUmgr) client over UDP or a serial
//! line, speaking the core's SMP types ([`hwirl_core::wire`]) as `hwirl-fw serve` and
//! Zephyr's MCUmgr do, so it talks to both, and `smpmgr` talks to `hwirl-fw`.
//!
//! An update is: MCUmgr parameters (the firmware's buffer size), the upload (offset 0
//! with the length and SHA-256, then chunks from the offset the firmware answers: an
//! interrupted upload resumes there), a reset (the firmware boots the new image in its
//! test state, self-tests and confirms it), and an image state read (what runs now).
//! Every exchange is retried a bounded number of times with a doubling backoff; an upload
//! whose offset does not advance for as many answers is given up, so no firmware can keep
//! the client busy forever.
//!
//! ```no_run
//! use hwirl::flash::{FlashConfig, Target, flash};
//!
//! // Update a vehicle that serves SMP on loopback UDP (`hwirl-fw serve`).
//! let image = std::fs::read("lm3.hwi")?;
//! let target = Target::Udp("127.0.0.1:1337".parse()?);
//! let report = flash(&target, &image, &FlashConfig::default(), &mut |done, total| {
//!     eprintln!("{done}/{total} bytes");
//! })?;
//! println!("{report:?}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::fs::File;
use std::io::{self, Read, Write};
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsFd;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use hwirl_core::wire::image_digest;
use hwirl_core::wire::serial::{SerialDecoder, encode_frame};
use hwirl_core::wire::smp::{BUF_SIZE, Header, ImageState, ImageStates, Request, Response, Upload};

/// The largest UDP payload smpclient sends (an Ethernet MTU less the IP and UDP headers).
pub const UDP_PAYLOAD: usize = 1472;

/// Room for the header and the upload's other CBOR fields in a packet.
const UPLOAD_OVERHEAD: usize = 96;

/// Where the firmware is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// SMP over UDP (loopback only).
    Udp(SocketAddr),
    /// SMP serial framing on a serial device or pseudo-terminal.
    Serial(PathBuf),
}

impl std::fmt::Display for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Target::Udp(a) => write!(f, "udp {a}"),
            Target::Serial(p) => write!(f, "serial {}", p.display()),
        }
    }
}

/// How the client retries.
///
/// The record may grow (it is `#[non_exhaustive]`): outside this crate, start from
/// `FlashConfig::default()` and change what differs.
///
/// ```
/// use std::time::Duration;
/// use hwirl::flash::FlashConfig;
///
/// let c = FlashConfig::default().with_timeout(Duration::from_millis(100)).with_retries(40);
/// assert_eq!((c.timeout, c.retries), (Duration::from_millis(100), 40));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct FlashConfig {
    /// How long to wait for an answer.
    pub timeout: Duration,
    /// The first pause before a retransmission; it doubles on each consecutive failure.
    pub backoff: Duration,
    /// The largest pause.
    pub max_backoff: Duration,
    /// Consecutive failed exchanges (or answers without progress) before giving up.
    pub retries: u32,
}

impl Default for FlashConfig {
    fn default() -> Self {
        FlashConfig {
            timeout: Duration::from_millis(1000),
            backoff: Duration::from_millis(5),
            max_backoff: Duration::from_millis(500),
            retries: 16,
        }
    }
}

impl FlashConfig {
    /// The same settings, waiting `timeout` for each answer.
    pub fn with_timeout(self, timeout: Duration) -> FlashConfig {
        FlashConfig { timeout, ..self }
    }

    /// The same settings, pausing `first` before the first retransmission, doubling up to
    /// `max`.
    pub fn with_backoff(self, first: Duration, max: Duration) -> FlashConfig {
        FlashConfig {
            backoff: first,
            max_backoff: max,
            ..self
        }
    }

    /// The same settings, giving up after `retries` consecutive failed exchanges.
    pub fn with_retries(self, retries: u32) -> FlashConfig {
        FlashConfig { retries, ..self }
    }
}

/// What happened.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FlashReport {
    /// The firmware's buffer size (its MCUmgr parameters).
    pub buf_size: u32,
    /// Where the upload went on from: 0, or the offset an interrupted upload of the same
    /// image had reached (when it was beyond the first chunk).
    pub resumed_at: u32,
    /// Exchanges sent again (lost, damaged or unanswered).
    pub retransmissions: u32,
    /// The image states after the reset.
    pub states: ImageStates,
}

impl FlashReport {
    /// The running image's state, if an image runs.
    pub fn active(&self) -> Option<&ImageState> {
        self.states.iter().find(|s| s.active)
    }
}

/// Why flashing failed.
#[derive(Debug, thiserror::Error)]
pub enum FlashError {
    /// Not a loopback address.
    #[error(
        "{0}: only loopback addresses are allowed (the simulator listens on 127.0.0.0/8 or ::1)"
    )]
    NotLoopback(SocketAddr),
    /// The transport could not be opened.
    #[error("cannot open {target}: {source}")]
    Open {
        /// Where.
        target: String,
        /// The error.
        source: io::Error,
    },
    /// The link failed.
    #[error("link: {0}")]
    Io(#[from] io::Error),
    /// No answer after the retries.
    #[error("no answer from the firmware to {what} after {tries} tries")]
    Timeout {
        /// The request.
        what: &'static str,
        /// How often it was sent.
        tries: u32,
    },
    /// The upload did not advance.
    #[error("the firmware accepted nothing beyond offset {off} in {tries} answers")]
    Stalled {
        /// Where it stopped.
        off: u32,
        /// The answers without progress.
        tries: u32,
    },
    /// The firmware refused.
    #[error("the firmware refused {what}: {reason} (SMP rc {rc})")]
    Refused {
        /// The request.
        what: &'static str,
        /// The `MGMT_ERR` code.
        rc: u16,
        /// The firmware's reason.
        reason: String,
    },
    /// An answer that does not fit the request.
    #[error("unexpected answer to {what}")]
    Unexpected {
        /// The request.
        what: &'static str,
    },
    /// The image does not fit the protocol.
    #[error("image of {0} bytes is too long to flash")]
    TooLong(usize),
}

/// Progress of the upload: bytes acknowledged and the image length.
pub type Progress<'a> = &'a mut dyn FnMut(u64, u64);

/// A packet transport: send one packet, receive one (or none by the deadline).
trait Link {
    fn send(&mut self, packet: &[u8]) -> io::Result<()>;
    fn recv(&mut self, deadline: Instant) -> io::Result<Option<Vec<u8>>>;
    /// The largest packet this transport carries.
    fn max_packet(&self) -> usize;
}

struct Udp(UdpSocket);

impl Link for Udp {
    fn send(&mut self, packet: &[u8]) -> io::Result<()> {
        self.0.send(packet).map(|_| ())
    }

    fn recv(&mut self, deadline: Instant) -> io::Result<Option<Vec<u8>>> {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Ok(None);
        }
        self.0.set_read_timeout(Some(left))?;
        let mut buf = vec![0u8; BUF_SIZE];
        match self.0.recv(&mut buf) {
            Ok(n) => {
                buf.truncate(n);
                Ok(Some(buf))
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::ConnectionRefused
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }

    fn max_packet(&self) -> usize {
        UDP_PAYLOAD
    }
}

struct Serial {
    port: File,
    decoder: Box<SerialDecoder>,
}

impl Link for Serial {
    fn send(&mut self, packet: &[u8]) -> io::Result<()> {
        let port = &mut self.port;
        encode_frame(packet, &mut |line| port.write_all(line))
            .map_err(|e| e.unwrap_or_else(|| io::Error::other("packet too long")))
    }

    fn recv(&mut self, deadline: Instant) -> io::Result<Option<Vec<u8>>> {
        let mut byte = [0u8; 256];
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            let mut fds = [rustix::event::PollFd::new(
                &self.port,
                rustix::event::PollFlags::IN,
            )];
            let ts = rustix::event::Timespec {
                tv_sec: left.as_secs() as _,
                tv_nsec: left.subsec_nanos() as _,
            };
            if rustix::event::poll(&mut fds, Some(&ts)).map_err(io::Error::from)? == 0 {
                return Ok(None);
            }
            let n = match self.port.read(&mut byte) {
                Ok(n) => n,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => 0,
                Err(e) => return Err(e),
            };
            for &b in &byte[..n] {
                if let Some(Ok(packet)) = self.decoder.push(b) {
                    return Ok(Some(packet.to_vec()));
                }
            }
        }
    }

    fn max_packet(&self) -> usize {
        // The serial frame's length and CRC share the firmware's buffer.
        BUF_SIZE - 4
    }
}

fn open(target: &Target) -> Result<Box<dyn Link>, FlashError> {
    let open_err = |source| FlashError::Open {
        target: target.to_string(),
        source,
    };
    match target {
        Target::Udp(addr) => {
            if !addr.ip().is_loopback() {
                return Err(FlashError::NotLoopback(*addr));
            }
            let local: SocketAddr = if addr.is_ipv4() {
                "127.0.0.1:0".parse().expect("a valid address")
            } else {
                "[::1]:0".parse().expect("a valid address")
            };
            let socket = UdpSocket::bind(local).map_err(open_err)?;
            socket.connect(addr).map_err(open_err)?;
            Ok(Box::new(Udp(socket)))
        }
        Target::Serial(path) => {
            let port = File::options()
                .read(true)
                .write(true)
                .open(path)
                .map_err(open_err)?;
            // Raw mode: no echo, no line editing, 8-bit clean.
            if let Ok(mut t) = rustix::termios::tcgetattr(port.as_fd()) {
                t.make_raw();
                rustix::termios::tcsetattr(port.as_fd(), rustix::termios::OptionalActions::Now, &t)
                    .map_err(|e| open_err(e.into()))?;
            }
            Ok(Box::new(Serial {
                port,
                decoder: Box::new(SerialDecoder::new()),
            }))
        }
    }
}

struct Client {
    link: Box<dyn Link>,
    seq: u8,
    options: FlashConfig,
    retransmissions: u32,
}

/// An answer, owned.
enum Answer {
    Upload(u32),
    States(ImageStates),
    Params(u32),
    Done,
}

impl Client {
    /// The pause before the `failures`-th consecutive retransmission.
    fn backoff(&self, failures: u32) -> Duration {
        let factor = 1u32 << failures.min(16);
        (self.options.backoff * factor).min(self.options.max_backoff)
    }

    /// Send `request` until it is answered (at most `retries` + 1 times).
    fn exchange(
        &mut self,
        what: &'static str,
        request: &Request<'_>,
    ) -> Result<Answer, FlashError> {
        let mut packet = vec![0u8; BUF_SIZE];
        let mut failures = 0;
        loop {
            self.seq = self.seq.wrapping_add(1);
            let n = request
                .encode(self.seq, &mut packet)
                .map_err(|_| FlashError::TooLong(packet.len()))?;
            self.link.send(&packet[..n])?;
            let deadline = Instant::now() + self.options.timeout;
            while let Some(bytes) = self.link.recv(deadline)? {
                let Ok((header, response)) = Response::decode(&bytes) else {
                    continue;
                };
                if header.seq != self.seq || !answers(&header, request) {
                    // A late answer to an earlier try: ignored.
                    continue;
                }
                return match response {
                    Response::Upload { off, .. } => Ok(Answer::Upload(off)),
                    Response::States(s) => Ok(Answer::States(s)),
                    Response::Params { buf_size, .. } => Ok(Answer::Params(buf_size)),
                    Response::Error { rc, rsn } => Err(FlashError::Refused {
                        what,
                        rc,
                        reason: rsn.to_string(),
                    }),
                    Response::Echo { .. }
                    | Response::Done
                    | Response::Bootloader { .. }
                    | Response::BootMode { .. }
                    | Response::StatList(_)
                    | Response::Stats(_) => Ok(Answer::Done),
                };
            }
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

fn answers(header: &Header, request: &Request<'_>) -> bool {
    let (_, group, id) = request.route();
    header.group == group && header.id == id
}

/// Flash `image` to the firmware at `target`.
///
/// # Errors
/// See [`FlashError`]: the transport, timeouts after the retries, an upload that stalls,
/// refusals (with the firmware's reason).
pub fn flash(
    target: &Target,
    image: &[u8],
    options: &FlashConfig,
    progress: Progress<'_>,
) -> Result<FlashReport, FlashError> {
    let len = u32::try_from(image.len()).map_err(|_| FlashError::TooLong(image.len()))?;
    let mut c = Client {
        link: open(target)?,
        seq: 0,
        options: *options,
        retransmissions: 0,
    };
    let buf_size = match c.exchange("the MCUmgr parameters", &Request::Params)? {
        Answer::Params(b) => b,
        _ => {
            return Err(FlashError::Unexpected {
                what: "the MCUmgr parameters",
            });
        }
    };
    let packet = c.link.max_packet().min(buf_size as usize);
    // Whole 8-byte words, so every chunk ends on a flash word.
    let chunk = (packet.saturating_sub(UPLOAD_OVERHEAD) / 8 * 8).max(8);
    let sha = image_digest(image);
    let mut off = 0u32;
    let mut resumed_at = None;
    let mut stalled = 0;
    progress(0, u64::from(len));
    loop {
        let end = (off as usize + chunk).min(image.len());
        let first = off == 0;
        let u = Upload {
            image: 0,
            off,
            data: &image[off as usize..end],
            len: first.then_some(len),
            sha: first.then_some(sha),
            upgrade: false,
        };
        let next = match c.exchange("the upload", &Request::Upload(u))? {
            Answer::Upload(n) if n <= len => n,
            _ => return Err(FlashError::Unexpected { what: "the upload" }),
        };
        if first && resumed_at.is_none() {
            // An interrupted upload of the same image answers beyond the first chunk.
            resumed_at = Some(if next > end as u32 { next } else { 0 });
        }
        if next > off {
            stalled = 0;
        } else {
            stalled += 1;
            if stalled > options.retries {
                return Err(FlashError::Stalled {
                    off,
                    tries: stalled,
                });
            }
        }
        off = next;
        progress(u64::from(off), u64::from(len));
        if off == len {
            break;
        }
    }
    c.exchange("the reset", &Request::Reset)?;
    let states = match c.exchange("the image state read", &Request::StateRead)? {
        Answer::States(s) => s,
        _ => {
            return Err(FlashError::Unexpected {
                what: "the image state read",
            });
        }
    };
    Ok(FlashReport {
        buf_size,
        resumed_at: resumed_at.unwrap_or(0),
        retransmissions: c.retransmissions,
        states,
    })
}
