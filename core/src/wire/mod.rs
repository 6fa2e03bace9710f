//! The management protocol between the workstation and a vehicle's firmware: SMP, the
//! Simple Management Protocol of Zephyr's MCUmgr (clients: `smpmgr`, `smpclient`,
//! `mcumgr`, and `hwirl flash`). Host and firmware use this one definition.
//!
//! | module | what it holds |
//! | --- | --- |
//! | [`smp`] | the 8-byte SMP header, the CBOR requests and responses of the OS group (echo, reset, MCUmgr parameters) and the image group (state read and write, upload, erase), error codes |
//! | [`serial`] | SMP serial framing (Zephyr's "SMP over console"): base64 lines between `0x06 0x09` / `0x04 0x14` and a newline, a length and a CRC16-XMODEM |
//!
//! Over UDP (port [`smp::UDP_PORT`]) one datagram is one SMP packet; over a serial line
//! packets are framed by [`serial`]. Here too: what the firmware reports about its slots
//! ([`Slot`], [`SlotState`], [`Boot`]), the image digest and the public key id.

use core::fmt;

use serde::{Deserialize, Serialize};
use sha2::Digest as _;

use crate::image::{ImageError, PublicKey};

pub mod serial;
pub mod smp;

/// Size of an image digest (SHA-256).
pub const DIGEST_LEN: usize = 32;

/// Size of a public key id: the first bytes of the SHA-256 of the key.
pub const KEY_ID_LEN: usize = 8;

/// Largest length of a style name in [`Boot`] (the image format's limit).
pub const STYLE_LEN: usize = crate::image::STYLE_NAME_LEN;

/// The largest image sequence number (security counter) a firmware accepts: the image
/// format's [`MAX_SECURITY_COUNTER`](crate::image::MAX_SECURITY_COUNTER), 2^32 - 1, the
/// width of MCUboot's security counter TLV, so no image can carry a larger one and a typo
/// such as `--seq 18446744073709551615` is refused when the image is made; from the
/// maximum itself no update is possible, which at one release a second is 136 years away.
pub const MAX_SEQUENCE: u64 = crate::image::MAX_SECURITY_COUNTER as u64;

/// A SHA-256 image digest.
pub type Digest = [u8; DIGEST_LEN];

/// What an image slot holds, as the boot step found it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SlotState {
    /// No boot record and nothing written.
    Empty,
    /// No boot record, but not erased: an update that did not finish.
    Incomplete,
    /// A boot record, but the image fails validation: never booted.
    Invalid {
        /// The first failed check.
        error: ImageError,
    },
    /// Valid and committed, not marked for a test: it never boots until an SMP image
    /// state write marks it (MCUmgr's "test", or "confirm" for a permanent upgrade).
    Staged {
        /// The image's sequence number.
        sequence: u64,
    },
    /// Valid and committed, but its sequence number is below the security counter: it
    /// never boots (MCUboot's hardware rollback protection).
    Revoked {
        /// The image's sequence number.
        sequence: u64,
        /// The security counter it is below.
        counter: u64,
    },
    /// Valid, committed and marked for a test: the next boot tests it.
    Pending {
        /// The image's sequence number.
        sequence: u64,
    },
    /// Booted in the test state and not confirmed: running its self-test now if it is the
    /// booted slot, else reverted.
    Attempted {
        /// The image's sequence number.
        sequence: u64,
    },
    /// Valid and confirmed by a successful self-test.
    Confirmed {
        /// The image's sequence number.
        sequence: u64,
    },
}

impl SlotState {
    /// The sequence number of a slot holding a valid image (bootable or not).
    pub const fn sequence(self) -> Option<u64> {
        match self {
            SlotState::Staged { sequence }
            | SlotState::Revoked { sequence, .. }
            | SlotState::Pending { sequence }
            | SlotState::Attempted { sequence }
            | SlotState::Confirmed { sequence } => Some(sequence),
            _ => None,
        }
    }

    /// How much the slot's contents are worth keeping: an update overwrites the slot of
    /// least worth (nothing, then an unfinished update, then an image this firmware
    /// refuses or that is below the security counter, then a reverted one, then a valid
    /// one).
    pub const fn worth(self) -> u8 {
        match self {
            SlotState::Empty => 0,
            SlotState::Incomplete => 1,
            SlotState::Invalid { .. } | SlotState::Revoked { .. } => 2,
            SlotState::Attempted { .. } => 3,
            SlotState::Staged { .. } | SlotState::Pending { .. } => 4,
            SlotState::Confirmed { .. } => 5,
        }
    }
}

/// One of the two image slots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Slot {
    /// The first slot.
    A,
    /// The second slot.
    B,
}

impl Slot {
    /// Both slots.
    pub const ALL: [Slot; 2] = [Slot::A, Slot::B];

    /// 0 for A, 1 for B.
    pub const fn index(self) -> usize {
        match self {
            Slot::A => 0,
            Slot::B => 1,
        }
    }

    /// The other slot.
    pub const fn other(self) -> Slot {
        match self {
            Slot::A => Slot::B,
            Slot::B => Slot::A,
        }
    }
}

impl fmt::Display for Slot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Slot::A => "A",
            Slot::B => "B",
        })
    }
}

/// What the firmware drives with.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Boot {
    /// A validated image from a slot.
    Image {
        /// The slot.
        slot: Slot,
        /// The image's sequence number.
        sequence: u64,
        /// The image's style name.
        style: heapless::String<STYLE_LEN>,
        /// Whether the image is confirmed (false while it runs its self-test).
        confirmed: bool,
    },
    /// No valid image: the built-in fallback policy (stay in lane, leave it when a
    /// collision is imminent).
    Fallback,
}

impl fmt::Display for Boot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Boot::Image {
                slot,
                sequence,
                style,
                confirmed,
            } => {
                let state = if *confirmed { "confirmed" } else { "testing" };
                write!(
                    f,
                    "slot {slot}, sequence {sequence}, style {style} ({state})"
                )
            }
            Boot::Fallback => f.write_str("no valid image: the built-in fallback policy"),
        }
    }
}

/// Incremental SHA-256 of an image, as an SMP upload names it (`sha`).
#[derive(Clone, Debug, Default)]
pub struct ImageHasher(sha2::Sha256);

impl ImageHasher {
    /// An empty hash.
    pub fn new() -> ImageHasher {
        ImageHasher(sha2::Sha256::new())
    }

    /// Add bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        self.0.update(bytes);
    }

    /// The digest of everything added.
    pub fn finish(self) -> Digest {
        self.0.finalize().into()
    }
}

/// SHA-256 of `image`.
pub fn image_digest(image: &[u8]) -> Digest {
    let mut h = ImageHasher::new();
    h.update(image);
    h.finish()
}

/// The id of a public key: the first [`KEY_ID_LEN`] bytes of its SHA-256.
pub fn key_id(key: &PublicKey) -> [u8; KEY_ID_LEN] {
    let d = image_digest(key.as_bytes());
    let mut id = [0u8; KEY_ID_LEN];
    for (o, b) in id.iter_mut().zip(d) {
        *o = b;
    }
    id
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digests_and_key_ids() {
        assert_eq!(
            image_digest(b"abc")[..4],
            [0xba, 0x78, 0x16, 0xbf] // SHA-256("abc") = ba7816bf...
        );
        let id = key_id(&crate::image::example_public_key());
        assert_eq!(
            id,
            image_digest(crate::image::example_public_key().as_bytes())[..8]
        );
    }

    #[test]
    fn the_slot_of_least_worth_is_overwritten_first() {
        let invalid = SlotState::Invalid {
            error: ImageError::Signature,
        };
        assert!(SlotState::Empty.worth() < invalid.worth());
        assert!(invalid.worth() < SlotState::Confirmed { sequence: 1 }.worth());
        assert_eq!(invalid.sequence(), None);
        assert_eq!(SlotState::Pending { sequence: 3 }.sequence(), Some(3));
    }
}
