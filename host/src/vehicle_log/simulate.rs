//! Vehicle logs of hwirl's own simulator: a known truth to import and fit against (tests,
//! benchmarks, the `simulated_log` example).
//!
//! Each track is one drive of [`Simulator`] on a chosen traffic model by a chosen driver;
//! every state is written as a log row whose gaps are the midpoints of the state's cells
//! (alongside: half a cell behind), so that importing the log with the same
//! [`GapGrid`] gives back exactly the simulated states and actions.

use std::io::{self, Write};

use hwirl_core::gap::GapGrid;
use hwirl_core::highway::{LaneTraffic, NO_CAR, PerRoadLane, RoadLane, State, TrafficModel};
use hwirl_core::simulator::Simulator;
use hwirl_core::style::{Policy, Style};

use crate::vehicle_log::{DRIVER_COLUMN, LOG_COLUMNS};

/// What to simulate: `tracks` drives of `rows` states each.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedLogConfig {
    /// The traffic the drives run in.
    pub traffic: TrafficModel,
    /// The driver of every track (its name is the `driver` column).
    pub style: Style,
    /// Number of tracks (drives); track `i` uses seed `seed + i`.
    pub tracks: u64,
    /// States per track (log rows).
    pub rows: u64,
    /// The recording step in seconds.
    pub step_s: f64,
    /// The grid whose cell midpoints the gaps are.
    pub grid: GapGrid,
    /// The first track's seed.
    pub seed: u64,
}

/// A traffic model far from [`TrafficModel::DEFAULT`] in every parameter: the truth that
/// the `simulated_log` example and the round-trip tests drive in and fit back.
pub const FAR_TRAFFIC: PerRoadLane<LaneTraffic> = [
    LaneTraffic {
        arrival: 0.35,
        closing: 0.45,
    },
    LaneTraffic {
        arrival: 0.15,
        closing: 0.60,
    },
    LaneTraffic {
        arrival: 0.50,
        closing: 0.25,
    },
];

impl SimulatedLogConfig {
    /// `tracks` drives of `rows` rows by MB in [`FAR_TRAFFIC`], 0.1 s steps, 10 m cells,
    /// first seed `seed`.
    pub fn far_traffic(tracks: u64, rows: u64, seed: u64) -> SimulatedLogConfig {
        SimulatedLogConfig {
            // Every probability of FAR_TRAFFIC is in (0, 1]: the model accepts it.
            traffic: TrafficModel::new(FAR_TRAFFIC).unwrap_or(TrafficModel::DEFAULT),
            style: Style::MB,
            tracks,
            rows,
            step_s: 0.1,
            grid: GapGrid::DEFAULT,
            seed,
        }
    }
}

/// The states of track `i` (from its start state on).
pub fn simulate_track(config: &SimulatedLogConfig, i: u64) -> Vec<State> {
    let mut sim = Simulator::new(config.traffic, config.seed.wrapping_add(i));
    let mut states = Vec::with_capacity(usize::try_from(config.rows).unwrap_or(0));
    let mut s = sim.state();
    for _ in 0..config.rows {
        states.push(s);
        s = sim.step(config.style.action(s));
    }
    states
}

/// The gap in metres whose cell is distance `d` on `grid` (its midpoint; distance 0: half
/// a cell behind, alongside); `None` for 9 and for a distance the grid cannot reach (a
/// range of fewer than 8 cells).
pub fn midpoint_gap(grid: GapGrid, d: u8) -> Option<f32> {
    let c = grid.cell_m();
    match d {
        0 => Some(-0.5 * c),
        NO_CAR.. => None,
        _ => {
            let lo = c * f32::from(d - 1);
            let hi = (c * f32::from(d)).min(grid.range_m());
            let g = 0.5 * (lo + hi);
            (grid.distance(Some(g)) == d).then_some(g)
        }
    }
}

/// Write the log of every track of `config` to `w`, with the `driver` column, calling
/// `tick()` after each track.
///
/// # Errors
/// A write fails, or a drive leaves the road (lanes 0 and 4 have no log rows) or reaches a
/// distance the grid cannot express.
pub fn write_simulated_log(
    config: &SimulatedLogConfig,
    w: &mut dyn Write,
    tick: &dyn Fn(),
) -> io::Result<()> {
    writeln!(w, "{},{DRIVER_COLUMN}", LOG_COLUMNS.join(","))?;
    let driver = config.style.name();
    for i in 0..config.tracks {
        for (step, s) in (0u32..).zip(simulate_track(config, i)) {
            let lane = s.lane().road().ok_or_else(|| {
                io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!(
                        "track {i} drove off the road (lane {}): a log has road lanes only",
                        s.lane().index()
                    ),
                )
            })?;
            let t = f64::from(step) * config.step_s;
            write!(w, "{i},{t:?},{},30", lane.lane().index())?;
            for k in RoadLane::ALL {
                let d = s.distance(k);
                match midpoint_gap(config.grid, d) {
                    Some(g) => write!(w, ",{g:?},3")?,
                    None if d == NO_CAR => write!(w, ",,")?,
                    None => {
                        return Err(io::Error::new(
                            io::ErrorKind::InvalidInput,
                            format!("distance {d} has no gap on this grid"),
                        ));
                    }
                }
            }
            writeln!(w, ",{driver}")?;
        }
        tick();
    }
    Ok(())
}
