//! # hwirl-core
//!
//! The part of hwirl that runs on a vehicle: `no_std`, no allocator, no `unsafe`.
//!
//! hwirl learns driving styles from demonstrations with inverse reinforcement learning on
//! abstract features (Chen et al., 2010, after Abbeel and Ng, 2004). The heavy training runs
//! on a workstation (crate `hwirl`); what is shared with the on-vehicle controller lives
//! here, so both sides use one definition:
//!
//! | module | what it holds |
//! | --- | --- |
//! | [`highway`] | the highway MDP: [`Lane`](highway::Lane), [`State`](highway::State), [`Action`](highway::Action), the dense index layout, the exact traffic dynamics ([`TrafficModel`](highway::TrafficModel)) |
//! | [`start`] | the start distribution ([`StartModel`](start::StartModel)): the ego's start lane and the traffic it starts in, one definition for the MDP's start vector and the simulator's first state |
//! | [`simulator`] | a seeded simulator of those dynamics and a drive summary, identical on host and firmware |
//! | [`style`] | the paper's 19 driving styles as deterministic rule policies, and a seeded noise wrapper |
//! | [`table`] | the packed policy table (10 actions in 3 bytes, 1,500 bytes) with O(1) total lookup |
//! | [`projection`] | the int8 feature projection, its quantizer, the fixed-point reward and the style deviation a vehicle reports (folder: `quantize`, `features`, `reward`, `deviation`) |
//! | [`image`] | the signed image format (`core/IMAGE.md`): one checking constructor, a no-alloc builder (folder: `layout` (private offsets), `error`, `section`, `header`, `validate`, `build`, `example`) |
//! | [`planner`] | on-board re-planning: value iteration of the highway with an image's reward for another [`TrafficModel`](highway::TrafficModel), in fixed point, in slices of bounded work, in 28 KB the caller owns ([`Planner`](planner::Planner), [`PlanBuffers`](planner::PlanBuffers)) |
//! | [`estimator`] | the traffic a vehicle sees: per-lane arrival and closing estimates from observed states, with the image's training traffic as a Beta prior, and the band test that triggers a re-plan ([`TrafficEstimator`](estimator::TrafficEstimator)) |
//! | [`trajectory`] | the trajectory CSV (`t,lane,d1,d2,d3,action`) that `hwirl drive --csv` writes and the firmware serves as its recorded drive, any byte range of it rendered from the steps |
//! | [`wire`] | the management protocol shared by `hwirl flash` and the firmware: SMP (MCUmgr) packets, their CBOR bodies, serial framing |
//!
//! Everything has a fixed size known at compile time ([`highway::STATES`],
//! [`highway::MAX_SUCCESSORS`], ...): transition lists are fixed-capacity
//! [`heapless::Vec`]s, so a controller can use the crate with static memory only.
//! Conversions from raw numbers are checked and total (`from_index` returns an `Option`),
//! and nothing in the crate panics on input.
//!
//! Data flows one way: the host packs a learned policy (and its projection) into an image
//! with [`image::ImageBuilder`]; the firmware turns received bytes into an
//! [`image::ValidImage`] with [`image::ValidImage::validate`] (an MCUboot image: SHA-256, key
//! hash and Ed25519 signature included) and then looks up `image.policy().action(state)`
//! at every control step. The
//! worst-case sizes ([`image::MAX_IMAGE_LEN`], [`image::POLICY_IMAGE_LEN`]) are constants.
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::arithmetic_side_effects
    )
)]

#[cfg(test)]
extern crate std;

pub mod estimator;
pub mod gap;
pub mod highway;
pub mod image;
pub mod planner;
pub mod projection;
pub mod simulator;
pub mod start;
pub mod style;
pub mod table;
pub mod trajectory;
pub mod wire;
