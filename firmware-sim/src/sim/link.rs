//! A faulty serial link (after smoltcp's `FaultInjector`): seeded byte drops, duplicates
//! and corruption, in both directions, at given rates.
//!
//! ```
//! use hwirl_fw::serial::{Serial, SerialError};
//! use hwirl_fw::sim::link::{FaultyLink, LinkFaults};
//!
//! /// A link that records what it is sent.
//! struct Sink(Vec<u8>);
//! impl Serial for Sink {
//!     fn read(&mut self, _: &mut [u8]) -> Result<usize, SerialError> { Ok(0) }
//!     fn write_all(&mut self, b: &[u8]) -> Result<(), SerialError> {
//!         self.0.extend_from_slice(b);
//!         Ok(())
//!     }
//! }
//! let faults = LinkFaults { drop: 0.5, duplicate: 0.0, corrupt: 0.0, seed: 1 };
//! let mut link = FaultyLink::new(Sink(Vec::new()), faults);
//! link.write_all(&[7; 1000]).unwrap();
//! let n = link.inner().0.len();
//! assert!((400..600).contains(&n)); // about half were dropped
//! ```

#[allow(unused_imports)]
use std::prelude::rust_2024::*;
use std::vec::Vec;
#[allow(unused_imports)]
use std::{format, vec};

use hwirl_core::simulator::Rng;

use crate::serial::{Serial, SerialError};

/// Fault rates per byte, each in `[0, 1]`, and the seed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkFaults {
    /// Probability that a byte is lost.
    pub drop: f64,
    /// Probability that a byte arrives twice.
    pub duplicate: f64,
    /// Probability that a byte arrives with bits flipped.
    pub corrupt: f64,
    /// Seed of the fault generator.
    pub seed: u64,
}

impl LinkFaults {
    /// Whether no fault is ever injected.
    pub fn is_none(&self) -> bool {
        self.drop <= 0.0 && self.duplicate <= 0.0 && self.corrupt <= 0.0
    }
}

/// Counts of injected faults.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultCounts {
    /// Bytes dropped.
    pub dropped: u64,
    /// Bytes duplicated.
    pub duplicated: u64,
    /// Bytes corrupted.
    pub corrupted: u64,
}

/// A [`Serial`] link with faults injected into both directions.
#[derive(Debug)]
pub struct FaultyLink<S> {
    inner: S,
    faults: LinkFaults,
    rng: Rng,
    counts: FaultCounts,
    pending: Vec<u8>,
}

impl<S: Serial> FaultyLink<S> {
    /// Wrap `inner`.
    pub fn new(inner: S, faults: LinkFaults) -> FaultyLink<S> {
        FaultyLink {
            inner,
            faults,
            rng: Rng::new(faults.seed),
            counts: FaultCounts::default(),
            pending: Vec::new(),
        }
    }

    /// The wrapped link.
    pub const fn inner(&self) -> &S {
        &self.inner
    }

    /// Whether bytes already read from the wrapped link wait to be taken (a read returns
    /// them without waiting).
    pub fn has_pending(&self) -> bool {
        !self.pending.is_empty()
    }

    /// The faults injected so far.
    pub const fn counts(&self) -> FaultCounts {
        self.counts
    }

    /// Pass `bytes` through the faults into `out`.
    fn mangle(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        for &b in bytes {
            if self.rng.next_f64() < self.faults.drop {
                self.counts.dropped += 1;
                continue;
            }
            let b = if self.rng.next_f64() < self.faults.corrupt {
                self.counts.corrupted += 1;
                // A non-zero mask: the byte really changes.
                b ^ (1 + self.rng.below(255) as u8)
            } else {
                b
            };
            out.push(b);
            if self.rng.next_f64() < self.faults.duplicate {
                self.counts.duplicated += 1;
                out.push(b);
            }
        }
    }
}

impl<S: Serial> Serial for FaultyLink<S> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, SerialError> {
        if self.pending.is_empty() {
            let mut raw = std::vec![0u8; buf.len()];
            let n = self.inner.read(&mut raw)?;
            let mut out = Vec::with_capacity(2 * n);
            self.mangle(raw.get(..n).unwrap_or(&[]), &mut out);
            self.pending = out;
        }
        let n = self.pending.len().min(buf.len());
        for (d, s) in buf.iter_mut().zip(self.pending.drain(..n)) {
            *d = s;
        }
        Ok(n)
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), SerialError> {
        let mut out = Vec::with_capacity(2 * bytes.len());
        self.mangle(bytes, &mut out);
        self.inner.write_all(&out)
    }
}
