//! Demonstrations and drives: running a driver on the highway simulator, trajectories and
//! their CSV form, where a driver comes from, and several drivers on one traffic.
//!
//! | module | what it holds |
//! | --- | --- |
//! | [`drive`] | simulated drives of a style or a policy, trajectories (CSV), summaries |
//! | `source` | where a driver comes from (a style, a policy table, an image, a recording) and loading it |
//! | `side_by_side` | several drivers through one traffic, their tracks and running agreement |
//!
//! ```
//! use hwirl::core::style::Style;
//! use hwirl::demo::{DriveConfig, drive, episode_of};
//!
//! // Two minutes of LM3 at 10 Hz, traffic seed 7: the same seed gives the same drive.
//! let config = DriveConfig::new(1200, 7);
//! let run = drive(&Style::LM3, &config);
//! assert_eq!(run.trajectory.len(), 1200);
//! assert_eq!(episode_of(&run.trajectory), episode_of(&drive(&Style::LM3, &config).trajectory));
//! ```

pub(crate) mod drive;
pub(crate) mod side_by_side;
pub(crate) mod source;

pub use drive::{
    Drive, DriveConfig, Step, SummaryJson, TRAJECTORY_HEADER, drive, drive_steps, drive_to_csv,
    episode_of, parse_trajectory, read_trajectory_csv, write_trajectory_csv,
};
pub use side_by_side::{
    Agreement, Track, Traffic, TrafficMismatch, TrafficOrigin, drive_through, shared_traffic,
};
pub use source::{Driver, ImagePolicy, PolicySource, read_image_policy};
