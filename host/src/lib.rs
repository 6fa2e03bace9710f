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
//!
//! The binary `hwirl` only parses arguments and calls these functions.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod drive;
pub mod experiment;
pub mod features;
pub mod files;
pub mod irl;
pub mod mdp;
pub mod pca;
pub mod policy;
pub mod solve;

pub use hwirl_core as core;
