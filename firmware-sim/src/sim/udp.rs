//! SMP over UDP, as Zephyr's MCUmgr UDP transport: one datagram is one SMP packet, each
//! answered to the address it came from. Every request stands alone, so an idle, slow or
//! silent client holds nothing but an upload it began (until
//! [`SESSION_IDLE_US`](crate::update::SESSION_IDLE_US) passes); a send never waits for a
//! client.

use std::hash::{DefaultHasher, Hash, Hasher};
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
#[allow(unused_imports)]
use std::prelude::rust_2024::*;
use std::time::Duration;

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::simulator::Rng;
use hwirl_core::wire::smp::BUF_SIZE;

use crate::firmware::{Answered, Firmware};
use crate::serial::Clock;
use crate::sim::link::LinkFaults;
use crate::update::ClientId;

/// How long a [`UdpEndpoint::poll`] waits for a datagram.
pub const POLL_INTERVAL: Duration = Duration::from_millis(50);

/// The client id of a UDP peer (a hash of its address and port).
pub fn client_id(peer: SocketAddr) -> ClientId {
    let mut h = DefaultHasher::new();
    peer.hash(&mut h);
    h.finish()
}

/// A bound socket and its buffers; datagrams are dropped (either way) at the rate of
/// `faults.drop`.
#[derive(Debug)]
pub struct UdpEndpoint {
    socket: UdpSocket,
    faults: LinkFaults,
    rng: Rng,
    packet: Vec<u8>,
    out: Vec<u8>,
    dropped: u64,
}

/// One datagram served.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Served {
    /// Who sent it.
    pub peer: SocketAddr,
    /// What answering it led to.
    pub answered: Answered,
}

impl UdpEndpoint {
    /// Serve on `socket` (its read timeout is set to [`POLL_INTERVAL`]).
    ///
    /// # Errors
    /// The socket option cannot be set.
    pub fn new(socket: UdpSocket, faults: LinkFaults) -> std::io::Result<UdpEndpoint> {
        socket.set_read_timeout(Some(POLL_INTERVAL))?;
        Ok(UdpEndpoint {
            socket,
            faults,
            rng: Rng::new(faults.seed),
            // One byte over the buffer: a longer datagram arrives cut to it and is answered
            // EMSGSIZE by `Firmware::handle`, not as a truncated packet.
            packet: std::vec![0; BUF_SIZE + 1],
            out: std::vec![0; BUF_SIZE],
            dropped: 0,
        })
    }

    /// The address served.
    ///
    /// # Errors
    /// The socket has none.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The socket (for a loop that waits on several ports itself).
    pub const fn socket(&self) -> &UdpSocket {
        &self.socket
    }

    /// Datagrams dropped by the injected faults.
    pub const fn dropped(&self) -> u64 {
        self.dropped
    }

    fn lose(&mut self) -> bool {
        let lost = self.faults.drop > 0.0 && self.rng.next_f64() < self.faults.drop;
        self.dropped += u64::from(lost);
        lost
    }

    /// Wait up to [`POLL_INTERVAL`] for a datagram and answer it; a reset it asks for is
    /// done after the answer went out. `None` when nothing (whole) arrived.
    ///
    /// # Errors
    /// The socket failed, or the flash failed during a reset.
    pub fn poll<F: NorFlash, C: Clock>(
        &mut self,
        fw: &mut Firmware<F>,
        buf: &mut [u8],
        clock: &mut C,
    ) -> std::io::Result<Option<Served>> {
        let (n, peer) = match self.socket.recv_from(&mut self.packet) {
            Ok(got) => got,
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) =>
            {
                return Ok(None);
            }
            // An ICMP "port unreachable" from an earlier answer: that client is gone.
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => return Ok(None),
            Err(e) => return Err(e),
        };
        if self.lose() {
            return Ok(None);
        }
        let packet = self.packet.get(..n).unwrap_or(&[]);
        let answered = fw.handle(packet, client_id(peer), &mut self.out, buf, clock);
        if answered.len > 0 && !self.lose() {
            // A failed send (the client is gone) is the client's loss, not the server's.
            let _ = self
                .socket
                .send_to(self.out.get(..answered.len).unwrap_or(&[]), peer);
        }
        if answered.reset {
            fw.reset(buf, clock)
                .map_err(|_| std::io::Error::other("flash error during the reset"))?;
        }
        Ok(Some(Served { peer, answered }))
    }
}
