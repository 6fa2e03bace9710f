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
//! Two conditions are waited out instead of failing:
//! * *busy*: the firmware answers an upload with `EBUSY` while another client's upload
//!   session is open (MCUmgr's firmware drops an idle session after 10 s; `hwirl-fw` does
//!   so too, and also answers `EBUSY` while its flash-wear budget is spent). The client
//!   retries with its backoff for up to [`FlashConfig::busy_wait`] (15 s by default);
//! * *a lossy line*: on a serial line every byte can be lost, so a long frame is lost far
//!   more often than a short one. After [`SHRINK_AFTER`] lost exchanges in a row the
//!   client halves its upload chunks (down to [`MIN_CHUNK`] bytes), and doubles them again
//!   after [`GROW_AFTER`] answered ones in a row, up to what the firmware's buffer allows.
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

use std::io;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use hwirl_core::wire::image_digest;
use hwirl_core::wire::smp::{
    BUF_SIZE, Header, ImageState, ImageStates, Request, Response, Upload, rc,
};

mod link;

use link::{Link, open};

/// The largest UDP payload smpclient sends (an Ethernet MTU less the IP and UDP headers;
/// the core's definition, which the firmware's answers keep to as well).
pub const UDP_PAYLOAD: usize = hwirl_core::wire::smp::UDP_PAYLOAD;

/// Room for the header and the upload's other CBOR fields in a packet.
const UPLOAD_OVERHEAD: usize = 96;

/// Lost upload exchanges in a row after which the chunks are halved.
pub const SHRINK_AFTER: u32 = 3;
/// Answered upload exchanges in a row after which the chunks are doubled again.
pub const GROW_AFTER: u32 = 8;
/// The smallest upload chunk, in bytes (whole 8-byte flash words).
pub const MIN_CHUNK: usize = 32;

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
    /// How long an upload answered `EBUSY` (another client's session, the wear budget) is
    /// retried before giving up.
    pub busy_wait: Duration,
}

impl Default for FlashConfig {
    fn default() -> Self {
        FlashConfig {
            timeout: Duration::from_millis(1000),
            backoff: Duration::from_millis(5),
            max_backoff: Duration::from_millis(500),
            retries: 16,
            busy_wait: Duration::from_secs(15),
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

    /// The same settings, retrying an upload answered `EBUSY` for up to `busy_wait`
    /// (zero: fail at the first `EBUSY`).
    pub fn with_busy_wait(self, busy_wait: Duration) -> FlashConfig {
        FlashConfig { busy_wait, ..self }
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
    /// Time spent waiting for the firmware to stop answering `EBUSY`.
    pub busy: Duration,
    /// The smallest upload chunk used, in bytes (below the first one: the line lost frames).
    pub min_chunk: usize,
    /// The first upload chunk, in bytes (what the firmware's buffer and the link allow).
    pub first_chunk: usize,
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
    #[error("no answer from the firmware to {what} after {tries} {}", plural(*tries, "try", "tries"))]
    Timeout {
        /// The request.
        what: &'static str,
        /// How often it was sent.
        tries: u32,
    },
    /// The upload did not advance.
    #[error("the firmware accepted nothing beyond offset {off} in {tries} {}", plural(*tries, "answer", "answers"))]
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

/// `one` for a count of 1, else `many` (for messages that state a count).
pub fn plural(n: u32, one: &'static str, many: &'static str) -> &'static str {
    if n == 1 { one } else { many }
}

/// Progress of the upload: bytes acknowledged and the image length.
pub type Progress<'a> = &'a mut dyn FnMut(u64, u64);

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
        self.exchange_within(what, request, self.options.retries)
    }

    /// Send `request` until it is answered, at most `retries` + 1 times.
    fn exchange_within(
        &mut self,
        what: &'static str,
        request: &Request<'_>,
        retries: u32,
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
                    | Response::Stats(_)
                    | Response::FileChunk { .. }
                    | Response::FileLen { .. } => Ok(Answer::Done),
                    Response::GroupError { group, rc, .. } => Err(FlashError::Refused {
                        what,
                        rc,
                        reason: format!("error {rc} of SMP group {group}"),
                    }),
                };
            }
            failures += 1;
            if failures > retries {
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
    let first_chunk = (packet.saturating_sub(UPLOAD_OVERHEAD) / 8 * 8).max(8);
    let sha = image_digest(image);
    let mut window = Window::new(first_chunk);
    let mut off = 0u32;
    let mut resumed_at = None;
    let mut stalled = 0;
    let mut busy = Duration::ZERO;
    let mut busy_tries = 0;
    progress(0, u64::from(len));
    loop {
        let end = (off as usize + window.chunk).min(image.len());
        let first = off == 0;
        let u = Upload {
            image: 0,
            off,
            data: &image[off as usize..end],
            len: first.then_some(len),
            sha: first.then_some(sha),
            upgrade: false,
        };
        // While the chunk can still shrink, give up on it after SHRINK_AFTER tries; at the
        // smallest chunk the full retries apply.
        let retries = match window.can_shrink() {
            true => SHRINK_AFTER - 1,
            false => options.retries,
        };
        let next = match c.exchange_within("the upload", &Request::Upload(u), retries) {
            Ok(Answer::Upload(n)) if n <= len => n,
            Ok(_) => return Err(FlashError::Unexpected { what: "the upload" }),
            Err(FlashError::Timeout { .. }) if window.can_shrink() => {
                window.lost();
                c.retransmissions += 1;
                continue;
            }
            Err(FlashError::Refused { rc: code, .. })
                if code == rc::EBUSY && busy < options.busy_wait =>
            {
                busy_tries += 1;
                let pause = c.backoff(busy_tries).min(options.busy_wait - busy);
                std::thread::sleep(pause);
                busy += pause.max(Duration::from_micros(1));
                continue;
            }
            Err(e) => return Err(e),
        };
        busy_tries = 0;
        window.answered();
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
        busy,
        min_chunk: window.smallest,
        first_chunk,
        states,
    })
}

/// The upload's chunk size: halved after [`SHRINK_AFTER`] lost exchanges in a row (the
/// exchange gives up after that many), doubled after [`GROW_AFTER`] answered ones in a
/// row, between [`MIN_CHUNK`] (or the first chunk, if smaller) and the first chunk.
struct Window {
    chunk: usize,
    first: usize,
    smallest: usize,
    answered: u32,
}

impl Window {
    fn new(first: usize) -> Window {
        Window {
            chunk: first,
            first,
            smallest: first,
            answered: 0,
        }
    }

    fn can_shrink(&self) -> bool {
        self.chunk > MIN_CHUNK
    }

    fn lost(&mut self) {
        self.chunk = (self.chunk / 2 / 8 * 8).max(MIN_CHUNK);
        self.smallest = self.smallest.min(self.chunk);
        self.answered = 0;
    }

    fn answered(&mut self) {
        self.answered += 1;
        if self.answered >= GROW_AFTER && self.chunk < self.first {
            self.chunk = (self.chunk * 2).min(self.first);
            self.answered = 0;
        }
    }
}
