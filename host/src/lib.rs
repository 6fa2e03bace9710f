//! # hwirl (host)
//!
//! The workstation side of hwirl: everything heavy, with std. It learns driving styles
//! from demonstrations with inverse reinforcement learning on abstract features (Chen et
//! al., 2010) and will export what it learns as compact, signed images for the vehicle.
//!
//! | module | what it holds |
//! | --- | --- |
//! | [`drive`] | simulated drives of a style or a learned policy, trajectories and summaries |
//! | [`policy`] | tabular policies (one action per state) and their CSV form |
//! | [`files`] | atomic output files and the typed error for bad input files |
//! | [`keys`] | Ed25519 signing keys: generation, key files |
//! | [`export`] | quantize, pack, sign and write policy images (`hwirl export`) |
//! | [`inspect`] | what an image holds and whether it passes every check (`hwirl inspect`) |
//!
//! The binary `hwirl` only parses arguments and calls these functions.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod drive;
pub mod export;
pub mod files;
pub mod inspect;
pub mod keys;
pub mod policy;

pub use hwirl_core as core;
