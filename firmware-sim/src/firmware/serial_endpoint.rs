//! [`SerialEndpoint`]: the SMP serial transport in front of [`Firmware::handle`]: SMP
//! serial frames in, answers framed back, resets done on request.

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::wire::serial::{FrameError, SerialDecoder, encode_frame};
use hwirl_core::wire::smp::{BUF_SIZE, Header};

use super::{Answered, Firmware, oversized_answer};
use crate::serial::{Clock, Serial, SerialError};
use crate::update::{ClientId, Refusal};

/// The SMP serial transport's state: the frame decoder and an answer buffer. One serial
/// port is one client.
#[derive(Debug)]
pub struct SerialEndpoint {
    decoder: SerialDecoder,
    resets: u32,
    refused: Option<Refusal>,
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
            refused: None,
            out: [0; BUF_SIZE],
            packet: [0; BUF_SIZE],
        }
    }

    /// Resets done on this port's request so far.
    pub const fn resets(&self) -> u32 {
        self.resets
    }

    /// The last upload refused on this port since the last call, and why (for the log).
    pub fn take_refused(&mut self) -> Option<Refusal> {
        self.refused.take()
    }

    /// Forget a partly received frame (a new connection).
    pub fn link_reset(&mut self) {
        self.decoder.reset();
    }

    /// Read what arrived on `serial` and answer every complete frame (a damaged one is
    /// dropped: the client times out and sends again; one over the buffer is answered
    /// `MGMT_ERR_EMSGSIZE`). Returns the bytes read.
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
            let answered = match self.decoder.push(byte) {
                Some(Ok(packet)) => {
                    let len = packet.len();
                    match self.packet.get_mut(..len) {
                        Some(dst) => dst.copy_from_slice(packet),
                        None => continue,
                    }
                    let packet = self.packet.get(..len).unwrap_or(&[]);
                    fw.handle(packet, SERIAL_CLIENT, &mut self.out, buf, clock)
                }
                Some(Err(FrameError::TooLong { header })) => match Header::decode(&header) {
                    Ok(h) => Answered {
                        len: oversized_answer(&h, &mut self.out),
                        reset: false,
                        refused: None,
                    },
                    Err(_) => continue,
                },
                _ => continue,
            };
            if answered.refused.is_some() {
                self.refused = answered.refused;
            }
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
