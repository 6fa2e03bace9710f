//! A serial port over a loopback TCP socket, and the wall clock.

use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
#[allow(unused_imports)]
use std::prelude::rust_2024::*;
use std::time::{Duration, Instant};
#[allow(unused_imports)]
use std::{format, vec};

use crate::serial::{Clock, Serial, SerialError};

/// How long a [`TcpSerial::read`] waits for bytes before returning none.
pub const POLL_INTERVAL: Duration = Duration::from_millis(5);

/// A TCP stream as a [`Serial`] port.
#[derive(Debug)]
pub struct TcpSerial {
    stream: TcpStream,
}

impl TcpSerial {
    /// Wrap `stream` (sets its read timeout to [`POLL_INTERVAL`] and disables Nagle).
    ///
    /// # Errors
    /// The socket options cannot be set.
    pub fn new(stream: TcpStream) -> std::io::Result<TcpSerial> {
        stream.set_read_timeout(Some(POLL_INTERVAL))?;
        stream.set_nodelay(true)?;
        Ok(TcpSerial { stream })
    }
}

impl Serial for TcpSerial {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, SerialError> {
        match self.stream.read(buf) {
            Ok(0) => Err(SerialError::Closed),
            Ok(n) => Ok(n),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => Ok(0),
            Err(e) if e.kind() == ErrorKind::Interrupted => Ok(0),
            Err(_) => Err(SerialError::Closed),
        }
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), SerialError> {
        self.stream
            .write_all(bytes)
            .map_err(|_| SerialError::Closed)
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
