//! The built-in fallback policy, driven when no slot holds a valid image: stay in lane,
//! and leave it when a collision is imminent.
//!
//! A collision happens when the ego arrives in a road lane whose closest car is level
//! (distance 0). In one step a car at distance `d >= 2` gets at most to `d - 1 >= 1`, a car
//! at 0 falls behind, and one at distance 1 may reach 0: so a lane is *safe* for the next
//! step unless its car is at distance 1, and off-road lanes are always safe. The policy
//! keeps its lane when that is safe; otherwise it steers to the nearest safe road lane
//! (the farther car first on a tie), and to the nearest shoulder when no road lane is safe.
//! From a shoulder it returns to the adjacent road lane as soon as that is safe. So it never
//! collides (a test drives it for 100,000 steps).
//!
//! ```
//! use hwirl_core::highway::{Lane, State};
//! use hwirl_core::style::Policy;
//! use hwirl_fw::fallback::Fallback;
//!
//! let calm = State::new(Lane::Middle, [9, 9, 9]).unwrap();
//! assert_eq!(Fallback.action(calm).target(), Lane::Middle);
//! let imminent = State::new(Lane::Middle, [9, 1, 3]).unwrap();
//! assert_eq!(Fallback.action(imminent).target(), Lane::Left);
//! ```

use hwirl_core::highway::{Action, Lane, State};
use hwirl_core::style::Policy;

/// The fallback policy (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Fallback;

/// Whether arriving in `lane` at the next step cannot be a collision.
fn safe(state: State, lane: Lane) -> bool {
    state.distance_in(lane) != Some(1)
}

impl Policy for Fallback {
    fn action(&self, state: State) -> Action {
        let lane = state.lane();
        let target = match lane {
            Lane::OffRoadLeft if safe(state, Lane::Left) => Lane::Left,
            Lane::OffRoadRight if safe(state, Lane::Right) => Lane::Right,
            Lane::OffRoadLeft | Lane::OffRoadRight => lane,
            _ if safe(state, lane) => lane,
            _ => {
                // Nearest safe road lane, the farther car first on a tie.
                let best = [Lane::Left, Lane::Middle, Lane::Right]
                    .into_iter()
                    .filter(|&l| l != lane && safe(state, l))
                    .min_by_key(|&l| {
                        let d = state.distance_in(l).unwrap_or(0);
                        (lane.distance_to(l), 9u8.saturating_sub(d))
                    });
                best.unwrap_or(if lane == Lane::Right {
                    Lane::OffRoadRight
                } else {
                    Lane::OffRoadLeft
                })
            }
        };
        Action::steer_to(target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hwirl_core::highway::TrafficModel;
    use hwirl_core::simulator::{DriveSummary, Simulator};

    #[test]
    fn the_fallback_never_collides_and_mostly_stays_on_the_road() {
        let mut sim = Simulator::new(TrafficModel::DEFAULT, 7);
        let mut summary = DriveSummary::new();
        for _ in 0..100_000 {
            let a = Fallback.action(sim.state());
            summary.record(sim.step(a));
        }
        assert_eq!(summary.collisions(), 0);
        assert!(summary.off_road_fraction() < 0.05, "{summary:?}");
    }

    #[test]
    fn no_safe_road_lane_means_the_nearest_shoulder() {
        let s = State::new(Lane::Left, [1, 1, 1]).unwrap();
        assert_eq!(Fallback.action(s).target(), Lane::OffRoadLeft);
        let s = State::new(Lane::Right, [1, 1, 1]).unwrap();
        assert_eq!(Fallback.action(s).target(), Lane::OffRoadRight);
        let s = State::new(Lane::OffRoadRight, [9, 9, 1]).unwrap();
        assert_eq!(Fallback.action(s).target(), Lane::OffRoadRight);
        let s = State::new(Lane::OffRoadRight, [9, 9, 2]).unwrap();
        assert_eq!(Fallback.action(s).target(), Lane::Right);
    }
}
