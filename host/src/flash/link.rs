//! The client's transports: SMP packets over loopback UDP, or in SMP serial frames on a
//! serial device or pseudo-terminal.

use std::fs::File;
use std::io::{self, Read, Write};
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsFd;
use std::time::Instant;

use hwirl_core::wire::serial::{SerialDecoder, encode_frame};
use hwirl_core::wire::smp::BUF_SIZE;

use super::{FlashError, Target, UDP_PAYLOAD};

/// A packet transport: send one packet, receive one (or none by the deadline).
pub(super) trait Link {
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

pub(super) fn open(target: &Target) -> Result<Box<dyn Link>, FlashError> {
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
