//! [`SerialEndpoint`]: the SMP serial transport in front of [`Firmware::handle`]: SMP
//! serial frames in, answers framed back, resets done on request.

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::wire::serial::{SerialDecoder, encode_frame};
use hwirl_core::wire::smp::BUF_SIZE;

use super::Firmware;
use crate::serial::{Clock, Serial, SerialError};
use crate::update::ClientId;

/// The SMP serial transport's state: the frame decoder and an answer buffer. One serial
/// port is one client.
#[derive(Debug)]
pub struct SerialEndpoint {
    decoder: SerialDecoder,
    resets: u32,
    out: [u8; BUF_SIZE],
    packet: [u8; BUF_SIZE],
}

impl Default for SerialEndpoint {
    fn default() -> Self {
        SerialEndpoint::new()
    }
}

/// The client id of the serial port.
pub const SERIAL_CLIENT: ClientId = 0;

impl SerialEndpoint {
    /// An idle endpoint.
    pub const fn new() -> SerialEndpoint {
        SerialEndpoint {
            decoder: SerialDecoder::new(),
            resets: 0,
            out: [0; BUF_SIZE],
            packet: [0; BUF_SIZE],
        }
    }

    /// Resets done on this port's request so far.
    pub const fn resets(&self) -> u32 {
        self.resets
    }

    /// Forget a partly received frame (a new connection).
    pub fn link_reset(&mut self) {
        self.decoder.reset();
    }

    /// Read what arrived on `serial` and answer every complete frame (a damaged one is
    /// dropped: the client times out and sends again). Returns the bytes read.
    ///
    /// # Errors
    /// The serial link failed or closed, or the flash failed during a reset.
    pub fn poll<F: NorFlash, S: Serial, C: Clock>(
        &mut self,
        fw: &mut Firmware<F>,
        serial: &mut S,
        buf: &mut [u8],
        clock: &mut C,
    ) -> Result<usize, SerialError> {
        let mut input = [0u8; 256];
        let n = serial.read(&mut input)?;
        for &byte in input.get(..n).unwrap_or(&[]) {
            let len = match self.decoder.push(byte) {
                Some(Ok(packet)) => {
                    let len = packet.len();
                    match self.packet.get_mut(..len) {
                        Some(dst) => dst.copy_from_slice(packet),
                        None => continue,
                    }
                    len
                }
                _ => continue,
            };
            let packet = self.packet.get(..len).unwrap_or(&[]);
            let answered = fw.handle(packet, SERIAL_CLIENT, &mut self.out, buf, clock);
            let answer = self.out.get(..answered.len).unwrap_or(&[]);
            if !answer.is_empty() {
                encode_frame(answer, &mut |line| serial.write_all(line))
                    .map_err(|e| e.unwrap_or(SerialError::Io))?;
            }
            if answered.reset {
                self.resets = self.resets.saturating_add(1);
                fw.reset(buf, clock).map_err(|_| SerialError::Io)?;
            }
        }
        Ok(n)
    }
}
