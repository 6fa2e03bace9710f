//! A pseudo-terminal as the firmware's serial port (SMP serial framing runs over it, as
//! over a UART), and the wall clock.
//!
//! [`Pty::open`] makes the pair (through `rustix`'s maintained `openpt`/`grantpt`/
//! `unlockpt`/`ptsname` wrappers, no unsafe code here) and keeps the terminal side open
//! in raw mode itself, so the firmware neither sees its own answers echoed nor a hang-up
//! when a client closes the port. Reads wait at most [`POLL_INTERVAL`]; a write that the
//! client does not drain within [`WRITE_TIMEOUT`] fails, so a client that never reads
//! cannot block the firmware.

use std::ffi::OsStr;
use std::fs::File;
use std::io::{ErrorKind, Read, Write};
use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::path::PathBuf;
#[allow(unused_imports)]
use std::prelude::rust_2024::*;
use std::time::{Duration, Instant};

use rustix::event::{PollFd, PollFlags, Timespec, poll};
use rustix::fs::{OFlags, fcntl_getfl, fcntl_setfl};
use rustix::pty::{OpenptFlags, grantpt, openpt, ptsname, unlockpt};
use rustix::termios::{OptionalActions, tcgetattr, tcsetattr};

use crate::serial::{Clock, Serial, SerialError};

/// How long a [`Pty`] read waits for bytes before returning none.
pub const POLL_INTERVAL: Duration = Duration::from_millis(20);

/// How long a write may wait for the client to drain the terminal.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(1);

/// The controller side of a pseudo-terminal, as a [`Serial`] port.
#[derive(Debug)]
pub struct Pty {
    master: File,
    /// The terminal side, held open (raw mode, no hang-up when a client closes it).
    _terminal: File,
    path: PathBuf,
    read_wait: Duration,
    write_wait: Duration,
}

fn timespec(d: Duration) -> Timespec {
    Timespec {
        tv_sec: d.as_secs() as _,
        tv_nsec: d.subsec_nanos() as _,
    }
}

impl Pty {
    /// Open a new pseudo-terminal pair.
    ///
    /// # Errors
    /// The system has no pseudo-terminals left, or a terminal call failed.
    pub fn open() -> std::io::Result<Pty> {
        let master: OwnedFd = openpt(OpenptFlags::RDWR | OpenptFlags::NOCTTY)?;
        grantpt(&master)?;
        unlockpt(&master)?;
        let name = ptsname(&master, Vec::new())?;
        let path = PathBuf::from(OsStr::from_bytes(name.as_bytes()));
        let terminal = File::options().read(true).write(true).open(&path)?;
        let mut t = tcgetattr(terminal.as_fd())?;
        t.make_raw();
        tcsetattr(terminal.as_fd(), OptionalActions::Now, &t)?;
        let flags = fcntl_getfl(&master)?;
        fcntl_setfl(&master, flags | OFlags::NONBLOCK)?;
        Ok(Pty {
            master: File::from(master),
            _terminal: terminal,
            path,
            read_wait: POLL_INTERVAL,
            write_wait: WRITE_TIMEOUT,
        })
    }

    /// The terminal's path (what a client opens, e.g. `smpmgr --port PATH`).
    pub fn path(&self) -> &std::path::Path {
        &self.path
    }

    /// How long a read waits for bytes ([`POLL_INTERVAL`] unless set; zero: a read only
    /// takes what arrived, for a loop that waits on several ports itself).
    pub fn set_read_wait(&mut self, d: Duration) {
        self.read_wait = d;
    }

    /// How long a write may wait for the client to drain the terminal ([`WRITE_TIMEOUT`]
    /// unless set): a loop that also drives keeps it short.
    pub fn set_write_wait(&mut self, d: Duration) {
        self.write_wait = d;
    }

    fn wait(&self, flags: PollFlags, d: Duration) -> bool {
        let mut fds = [PollFd::new(&self.master, flags)];
        matches!(poll(&mut fds, Some(&timespec(d))), Ok(n) if n > 0)
    }
}

impl AsFd for Pty {
    fn as_fd(&self) -> BorrowedFd<'_> {
        self.master.as_fd()
    }
}

impl Serial for Pty {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, SerialError> {
        if !self.wait(PollFlags::IN, self.read_wait) {
            return Ok(0);
        }
        match self.master.read(buf) {
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::Interrupted | ErrorKind::TimedOut
                ) =>
            {
                Ok(0)
            }
            // EIO: no client has the terminal open right now.
            Err(_) => Ok(0),
        }
    }

    fn write_all(&mut self, mut bytes: &[u8]) -> Result<(), SerialError> {
        let deadline = Instant::now() + self.write_wait;
        while !bytes.is_empty() {
            match self.master.write(bytes) {
                Ok(n) => bytes = bytes.get(n..).unwrap_or(&[]),
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return Err(SerialError::Io);
                    }
                    self.wait(PollFlags::OUT, left);
                }
                Err(_) => return Err(SerialError::Io),
            }
        }
        Ok(())
    }
}

/// The wall clock, in microseconds since it was made.
#[derive(Clone, Copy, Debug)]
pub struct StdClock {
    origin: Instant,
}

impl Default for StdClock {
    fn default() -> Self {
        StdClock::new()
    }
}

impl StdClock {
    /// A clock starting now.
    pub fn new() -> StdClock {
        StdClock {
            origin: Instant::now(),
        }
    }
}

impl Clock for StdClock {
    fn now_us(&mut self) -> u64 {
        u64::try_from(self.origin.elapsed().as_micros()).unwrap_or(u64::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Finding: a client that never reads blocked the server in `write_all`. A write the
    /// client does not drain fails after [`WRITE_TIMEOUT`] instead.
    #[test]
    fn a_client_that_never_reads_cannot_block_a_write() {
        let mut pty = Pty::open().unwrap();
        assert!(
            pty.path().starts_with("/dev/pts"),
            "{}",
            pty.path().display()
        );
        // Nobody reads the terminal side: the kernel's buffer fills, then the write times out.
        let flood = std::vec![b'x'; 4 << 20];
        let t = Instant::now();
        assert_eq!(pty.write_all(&flood), Err(SerialError::Io));
        let took = t.elapsed();
        assert!(
            took >= WRITE_TIMEOUT && took < WRITE_TIMEOUT * 3,
            "{took:?}"
        );
        // Reading waits at most the poll interval.
        let t = Instant::now();
        assert_eq!(pty.read(&mut [0u8; 16]), Ok(0));
        assert!(t.elapsed() < POLL_INTERVAL * 10);
    }
}
