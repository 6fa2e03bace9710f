//! The byte stream SMP serial framing runs over (a UART on a vehicle, a pseudo-terminal
//! in the simulator), and the clock the control loop is timed by.
//!
//! Both are deliberately small, so a real driver implements them in a few lines.

use core::fmt;

/// Why the serial link failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SerialError {
    /// The peer went away (a closed pseudo-terminal; a UART never reports it).
    Closed,
    /// The driver reported an error.
    Io,
}

impl core::error::Error for SerialError {}

impl fmt::Display for SerialError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            SerialError::Closed => "serial link closed",
            SerialError::Io => "serial link error",
        })
    }
}

/// A byte-stream serial port.
pub trait Serial {
    /// Read the bytes that arrived into `buf`; `Ok(0)` when none arrived within the
    /// driver's poll interval.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, SerialError>;
    /// Send all of `bytes`.
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), SerialError>;
}

/// A monotonic microsecond clock.
pub trait Clock {
    /// Microseconds since an arbitrary origin; never decreases.
    fn now_us(&mut self) -> u64;
}
