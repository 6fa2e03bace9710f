//! The generic MDP folder format: a public contract for exchanging MDPs with other tools.
//!
//! A folder of CSV files, each with a header row; states and actions are 0-based integers.
//!
//! | file | header | meaning |
//! | --- | --- | --- |
//! | `transitions.csv` | `state,action,next_state,probability` | every (state, action) present, its probabilities summing to 1 within 1e-9 |
//! | `start.csv` | `state,probability` | the start distribution (unlisted states: 0), summing to 1 |
//! | `features.csv` | `state,f0,f1,...` or `state,action,f0,f1,...` | state or state-action features, every state (pair) exactly once |
//! | demonstrations | `episode,t,state,action` | expert trajectories; `t` counts 0, 1, 2, ... within each episode |
//! | `episodes.csv` | `episode,style` | optional, beside `demonstrations.csv`: what each episode demonstrates (`hwirl export-mdp --demo-style` names the paper's styles); no reader needs it |
//!
//! The number of states is one more than the largest state in `transitions.csv` (as a
//! state or a next state) and the number of actions one more than the largest action, at
//! most [`MAX_ACTIONS`] (256: policies store an action as a byte).
//! Every malformed input is refused with an [`InputError`] naming the file, the line and
//! what is wrong.
//!
//! ```
//! use hwirl::mdp::Mdp;
//! use hwirl::core::highway::TrafficModel;
//! use hwirl::core::start::StartModel;
//! use hwirl::folder::{read_folder, write_highway};
//!
//! // The highway written in the format and read back as a generic sparse MDP.
//! let dir = tempfile::tempdir().unwrap();
//! write_highway(dir.path(), &TrafficModel::DEFAULT, &StartModel::DEFAULT).unwrap();
//! let folder = read_folder(dir.path()).unwrap();
//! assert_eq!((folder.mdp.num_states(), folder.mdp.num_actions()), (5000, 5));
//! ```

use std::io;
use std::path::Path;

use hwirl_core::highway::{Action, State, TrafficModel};
use hwirl_core::start::StartModel;

use crate::features::map::FeatureMap;
pub use crate::io::budget::MAX_STATES;
use crate::io::budget::{MAX_EPISODES, MAX_PAIR_FEATURES};
pub use crate::io::files::CsvFile;
use crate::io::files::{InputError, write_atomically};
use crate::mdp::{MAX_ACTIONS, Mdp, SUM_TOLERANCE, SparseMdp, check_shape};

/// An MDP read from a folder, with its features if the folder has them.
#[derive(Debug, Clone)]
pub struct MdpFolder {
    /// The transitions and start distribution.
    pub mdp: SparseMdp,
    /// The features, if `features.csv` exists.
    pub features: Option<FeatureMap>,
}

/// Read `transitions.csv`, `start.csv` and (if present) `features.csv` from `dir`.
pub fn read_folder(dir: &Path) -> Result<MdpFolder, InputError> {
    let transitions = dir.join("transitions.csv");
    if !dir.is_dir() {
        return Err(InputError::whole(
            dir,
            "not a folder (expected an MDP folder with transitions.csv and start.csv)",
        ));
    }
    let mdp = read_mdp(
        &CsvFile::read(&transitions)?,
        &CsvFile::read(&dir.join("start.csv"))?,
    )?;
    let features_path = dir.join("features.csv");
    let features = if features_path.exists() {
        Some(read_features(
            &CsvFile::read(&features_path)?,
            mdp.num_states(),
            mdp.num_actions(),
        )?)
    } else {
        None
    };
    Ok(MdpFolder { mdp, features })
}

/// Build the MDP from `transitions.csv` and `start.csv` already read.
pub fn read_mdp(transitions: &CsvFile, start: &CsvFile) -> Result<SparseMdp, InputError> {
    transitions.expect_header(&["state", "action", "next_state", "probability"])?;
    start.expect_header(&["state", "probability"])?;
    // (state, action, next state, probability, line); MAX_STATES keeps the indices in u32.
    let mut rows: Vec<(u32, u32, u32, f64, u64)> = Vec::with_capacity(transitions.len());
    let (mut states, mut actions) = (0usize, 0usize);
    for row in transitions.rows() {
        let s = row.index(0, MAX_STATES)?;
        let a = row.index(1, MAX_STATES)?;
        if a >= MAX_ACTIONS {
            return Err(row.error(format!(
                "field `action`: action {a} makes {} actions, more than the limit of {MAX_ACTIONS} (actions are stored as u8)",
                a + 1
            )));
        }
        let n = row.index(2, MAX_STATES)?;
        let p = row.number(3)?;
        if !(0.0..=1.0 + SUM_TOLERANCE).contains(&p) {
            return Err(row.error(format!("field `probability`: {p} is not in [0, 1]")));
        }
        states = states.max(s + 1).max(n + 1);
        actions = actions.max(a + 1);
        rows.push((s as u32, a as u32, n as u32, p, row.line()));
    }
    if rows.is_empty() {
        return Err(InputError::whole(
            transitions.path(),
            "no transitions (only a header)",
        ));
    }
    check_size(transitions, states, actions)?;
    // Order by (pair, next state) to build CSR rows and find duplicates: a counting sort
    // by pair (stable, linear), then each pair's few entries by next state (stable, and
    // skipped when the file lists them in order, as exported files do).
    let pairs = states * actions;
    let pair_of = |s: u32, a: u32| s as usize * actions + a as usize;
    let mut row_start = vec![0usize; pairs + 1];
    for &(s, a, ..) in &rows {
        row_start[pair_of(s, a) + 1] += 1;
    }
    let missing = row_start[1..].iter().position(|&c| c == 0);
    for pair in 0..pairs {
        row_start[pair + 1] += row_start[pair];
    }
    let mut fill = row_start.clone();
    // (next state, probability, line), in CSR order.
    let mut sorted = vec![(0u32, 0.0f64, 0u64); rows.len()];
    for &(s, a, n, p, line) in &rows {
        let slot = &mut fill[pair_of(s, a)];
        sorted[*slot] = (n, p, line);
        *slot += 1;
    }
    drop(rows);
    for w in row_start.windows(2) {
        let entries = &mut sorted[w[0]..w[1]];
        if !entries.is_sorted_by_key(|e| e.0) {
            entries.sort_by_key(|e| e.0);
        }
    }
    for pair in 0..pairs {
        let entries = &sorted[row_start[pair]..row_start[pair + 1]];
        if let Some(w) = entries.windows(2).find(|w| w[0].0 == w[1].0) {
            let (s, a, n) = (pair / actions, pair % actions, w[1].0);
            return Err(InputError::at(
                transitions.path(),
                w[1].2,
                format!("state {s} action {a} next_state {n} appears twice"),
            ));
        }
    }
    if let Some(pair) = missing {
        return Err(InputError::whole(
            transitions.path(),
            format!(
                "state {} has no transitions for action {} (every state needs every action)",
                pair / actions,
                pair % actions
            ),
        ));
    }
    // Each pair's probabilities sum to 1; an error names the line of its first entry.
    for pair in 0..pairs {
        let entries = &sorted[row_start[pair]..row_start[pair + 1]];
        let sum: f64 = entries.iter().map(|e| e.1).sum();
        if (sum - 1.0).abs() > SUM_TOLERANCE {
            return Err(InputError::at(
                transitions.path(),
                entries[0].2,
                format!(
                    "probabilities of state {} action {} sum to {sum}, not 1 (tolerance {SUM_TOLERANCE})",
                    pair / actions,
                    pair % actions
                ),
            ));
        }
    }
    let next = sorted.iter().map(|e| e.0).collect();
    let prob = sorted.iter().map(|e| e.1).collect();
    drop(sorted);
    let mut start_p = vec![0.0; states];
    let mut seen = vec![false; states];
    for row in start.rows() {
        let s = row.index(0, states)?;
        let p = row.number(1)?;
        if p < 0.0 {
            return Err(row.error(format!("field `probability`: {p} is negative")));
        }
        if std::mem::replace(&mut seen[s], true) {
            return Err(row.error(format!("state {s} appears twice")));
        }
        start_p[s] = p;
    }
    let total: f64 = start_p.iter().sum();
    if (total - 1.0).abs() > SUM_TOLERANCE {
        return Err(InputError::whole(
            start.path(),
            format!("start probabilities sum to {total}, not 1 (tolerance {SUM_TOLERANCE})"),
        ));
    }
    SparseMdp::new(states, actions, row_start, next, prob, start_p)
        .map_err(|e| InputError::whole(transitions.path(), e.to_string()))
}

/// Refuse to read `csv` for an MDP of `states` x `actions` that cannot be one (no state
/// or action, more than [`MAX_ACTIONS`] actions, more than [`MAX_STATES`] pairs): the
/// readers size their tables by these before reading a row.
fn check_size(csv: &CsvFile, states: usize, actions: usize) -> Result<(), InputError> {
    check_shape(states, actions).map_err(|e| InputError::whole(csv.path(), e.to_string()))?;
    Ok(())
}

/// Read `features.csv` for an MDP of `states` states and `actions` actions: state
/// features (`state,f0,...`, repeated for every action) or state-action features
/// (`state,action,f0,...`).
pub fn read_features(
    csv: &CsvFile,
    states: usize,
    actions: usize,
) -> Result<FeatureMap, InputError> {
    check_size(csv, states, actions)?;
    let header = csv.header();
    let per_action = header.get(1).map(String::as_str) == Some("action");
    let skip = if per_action { 2 } else { 1 };
    if header.first().map(String::as_str) != Some("state") || header.len() <= skip {
        return Err(InputError::at(
            csv.path(),
            1,
            format!(
                "wrong header: expected `state,f0,f1,...` or `state,action,f0,f1,...`, found `{}`",
                header.join(",")
            ),
        ));
    }
    let k = header.len() - skip;
    // The budget before the matrix: a header of 100,000 columns over a million states
    // would otherwise ask for 800 GB before the first row is read.
    let pairs = states * actions;
    if pairs.saturating_mul(k) > MAX_PAIR_FEATURES {
        return Err(InputError::at(
            csv.path(),
            1,
            format!(
                "{k} features x {pairs} state-action pairs is more than the limit of \
                 {MAX_PAIR_FEATURES} (pairs x features)"
            ),
        ));
    }
    let rows_expected = if per_action { states * actions } else { states };
    let mut phi = vec![0.0; states * actions * k];
    let mut seen = vec![false; rows_expected];
    for row in csv.rows() {
        let s = row.index(0, states)?;
        let (slot, a) = if per_action {
            let a = row.index(1, actions)?;
            (s * actions + a, Some(a))
        } else {
            (s, None)
        };
        if std::mem::replace(&mut seen[slot], true) {
            return Err(row.error(match a {
                Some(a) => format!("state {s} action {a} appears twice"),
                None => format!("state {s} appears twice"),
            }));
        }
        let values = (0..k)
            .map(|j| row.number(skip + j))
            .collect::<Result<Vec<_>, _>>()?;
        let targets = match a {
            Some(a) => a..a + 1,
            None => 0..actions,
        };
        for a in targets {
            let base = (s * actions + a) * k;
            phi[base..base + k].copy_from_slice(&values);
        }
    }
    if let Some(missing) = seen.iter().position(|&x| !x) {
        let what = if per_action {
            format!("state {} action {}", missing / actions, missing % actions)
        } else {
            format!("state {missing}")
        };
        return Err(InputError::whole(
            csv.path(),
            format!(
                "{what} has no features (every {} needs a row)",
                if per_action { "pair" } else { "state" }
            ),
        ));
    }
    FeatureMap::dense(states * actions, k, phi)
        .map_err(|e| InputError::whole(csv.path(), e.to_string()))
}

/// Read demonstrations (`episode,t,state,action`): a list of episodes of (state, action).
pub fn read_demonstrations(
    csv: &CsvFile,
    states: usize,
    actions: usize,
) -> Result<Vec<Vec<(usize, usize)>>, InputError> {
    check_size(csv, states, actions)?;
    csv.expect_header(&["episode", "t", "state", "action"])?;
    let mut episodes: Vec<(u64, Vec<(usize, usize)>)> = Vec::new();
    // The episode numbers seen, to refuse one that comes back (a set: a scan of the list
    // per new episode made 320,000 one-step episodes take a minute).
    let mut seen = std::collections::HashSet::new();
    for row in csv.rows() {
        let episode = row.integer(0)?;
        let t = row.integer(1)?;
        let s = row.index(2, states)?;
        let a = row.index(3, actions)?;
        match episodes.last_mut() {
            Some((e, steps)) if *e == episode => {
                if t != steps.len() as u64 {
                    return Err(row.error(format!(
                        "field `t`: expected {} in episode {episode}, found {t}",
                        steps.len()
                    )));
                }
                steps.push((s, a));
            }
            _ => {
                if !seen.insert(episode) {
                    return Err(row.error(format!(
                        "episode {episode} appears again after another episode (rows of an episode must be together)"
                    )));
                }
                if t != 0 {
                    return Err(row.error(format!(
                        "field `t`: episode {episode} must start at t = 0, found {t}"
                    )));
                }
                if episodes.len() == MAX_EPISODES {
                    return Err(
                        row.error(format!("more than the limit of {MAX_EPISODES} episodes"))
                    );
                }
                episodes.push((episode, vec![(s, a)]));
            }
        }
    }
    if episodes.is_empty() {
        return Err(InputError::whole(
            csv.path(),
            "no demonstration steps (only a header)",
        ));
    }
    Ok(episodes.into_iter().map(|(_, steps)| steps).collect())
}

/// Names of the state features [`write_highway`] exports.
pub const HIGHWAY_FEATURES: [&str; 8] = [
    "lane0",
    "lane1",
    "lane2",
    "lane3",
    "lane4",
    "collision",
    "off_road",
    "car_close",
];

/// The exported highway's state features: the lane (one-hot), collision, off-road, and
/// "a car is 1 or 2 grids ahead in the ego's lane".
pub fn highway_state_features(s: State) -> [f64; 8] {
    let mut f = [0.0; 8];
    f[usize::from(s.lane().index())] = 1.0;
    f[5] = f64::from(u8::from(s.is_collision()));
    f[6] = f64::from(u8::from(s.is_off_road()));
    f[7] = f64::from(u8::from(matches!(s.distance_in(s.lane()), Some(1 | 2))));
    f
}

/// Write the highway MDP into `dir` in the folder format: `transitions.csv` (exact, from
/// `hwirl-core`), `start.csv` (the states `start` gives a positive probability) and
/// `features.csv` (the state features of [`highway_state_features`]).
pub fn write_highway(dir: &Path, traffic: &TrafficModel, start: &StartModel) -> io::Result<()> {
    write_atomically(&dir.join("transitions.csv"), |w| {
        writeln!(w, "state,action,next_state,probability")?;
        for s in State::all() {
            for a in Action::ALL {
                for (n, p) in traffic.transitions(s, a) {
                    // `{:?}` prints the shortest text that parses back to the same f64.
                    writeln!(w, "{},{},{},{p:?}", s.index(), a.index(), n.index())?;
                }
            }
        }
        Ok(())
    })?;
    write_atomically(&dir.join("start.csv"), |w| {
        writeln!(w, "state,probability")?;
        for s in State::all() {
            let p = start.probability(traffic, s);
            if p > 0.0 {
                writeln!(w, "{},{p:?}", s.index())?;
            }
        }
        Ok(())
    })?;
    write_atomically(&dir.join("features.csv"), |w| {
        writeln!(w, "state,{}", HIGHWAY_FEATURES.join(","))?;
        for s in State::all() {
            let f: Vec<String> = highway_state_features(s)
                .iter()
                .map(|x| format!("{x}"))
                .collect();
            writeln!(w, "{},{}", s.index(), f.join(","))?;
        }
        Ok(())
    })
}

/// Write any sparse MDP into `dir` in the folder format: `transitions.csv` (rows in the
/// MDP's stored order, probabilities in the shortest text that parses back to the same
/// `f64`) and `start.csv` (the states of non-zero start probability). [`read_folder`]
/// reads it back as an equal MDP when each pair's successors are stored in ascending order.
pub fn write_mdp(dir: &Path, mdp: &SparseMdp) -> io::Result<()> {
    let na = mdp.num_actions();
    write_atomically(&dir.join("transitions.csv"), |w| {
        writeln!(w, "state,action,next_state,probability")?;
        for i in 0..mdp.num_pairs() {
            for (n, p) in mdp.successors(i) {
                writeln!(w, "{},{},{n},{p:?}", i / na, i % na)?;
            }
        }
        Ok(())
    })?;
    write_atomically(&dir.join("start.csv"), |w| {
        writeln!(w, "state,probability")?;
        for (s, &p) in mdp.start().iter().enumerate() {
            if p > 0.0 {
                writeln!(w, "{s},{p:?}")?;
            }
        }
        Ok(())
    })
}

/// Write `episodes.csv` (`episode,style`): the name of what episode `i` of the
/// demonstrations beside it demonstrates, one row per episode.
pub fn write_episode_names(path: &Path, names: &[&str]) -> io::Result<()> {
    write_atomically(path, |w| {
        writeln!(w, "episode,style")?;
        for (e, name) in names.iter().enumerate() {
            writeln!(w, "{e},{name}")?;
        }
        Ok(())
    })
}

/// Write one demonstration per trajectory as `episode,t,state,action`.
pub fn write_demonstrations(path: &Path, episodes: &[Vec<(usize, usize)>]) -> io::Result<()> {
    write_atomically(path, |w| {
        writeln!(w, "episode,t,state,action")?;
        for (e, steps) in episodes.iter().enumerate() {
            for (t, (s, a)) in steps.iter().enumerate() {
                writeln!(w, "{e},{t},{s},{a}")?;
            }
        }
        Ok(())
    })
}

/// Read a `state,action,reward` file for an MDP of `states` x `actions` (unlisted pairs:
/// reward 0; a pair listed twice is refused).
pub fn read_reward(csv: &CsvFile, states: usize, actions: usize) -> Result<Vec<f64>, InputError> {
    check_size(csv, states, actions)?;
    csv.expect_header(&["state", "action", "reward"])?;
    let mut r = vec![0.0; states * actions];
    let mut seen = vec![false; states * actions];
    for row in csv.rows() {
        let s = row.index(0, states)?;
        let a = row.index(1, actions)?;
        let v = row.number(2)?;
        let i = s * actions + a;
        if std::mem::replace(&mut seen[i], true) {
            return Err(row.error(format!("state {s} action {a} appears twice")));
        }
        r[i] = v;
    }
    if csv.is_empty() {
        // A reward of 0 everywhere makes every policy optimal: surely not what was meant.
        return Err(InputError::whole(
            csv.path(),
            "no rewards (only a header; list at least one pair, unlisted pairs have reward 0)",
        ));
    }
    Ok(r)
}

/// Write a `state,action,reward` file.
pub fn write_reward(path: &Path, reward: &[f64], actions: usize) -> io::Result<()> {
    write_atomically(path, |w| {
        writeln!(w, "state,action,reward")?;
        for (i, r) in reward.iter().enumerate() {
            writeln!(w, "{},{},{r:?}", i / actions, i % actions)?;
        }
        Ok(())
    })
}

/// Write `state,action` for a policy of any MDP.
pub fn write_policy(path: &Path, policy: &[u8]) -> io::Result<()> {
    write_atomically(path, |w| {
        writeln!(w, "state,action")?;
        for (s, a) in policy.iter().enumerate() {
            writeln!(w, "{s},{a}")?;
        }
        Ok(())
    })
}

/// Write `state,value`.
pub fn write_values(path: &Path, values: &[f64]) -> io::Result<()> {
    write_atomically(path, |w| {
        writeln!(w, "state,value")?;
        for (s, v) in values.iter().enumerate() {
            writeln!(w, "{s},{v:?}")?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use hwirl_core::highway::ACTIONS;

    fn csv(name: &str, text: &str) -> CsvFile {
        CsvFile::parse(Path::new(name), text).unwrap()
    }

    fn mdp(t: &str, s: &str) -> Result<SparseMdp, String> {
        let t = CsvFile::parse(Path::new("transitions.csv"), t);
        let s = CsvFile::parse(Path::new("start.csv"), s);
        t.and_then(|t| s.and_then(|s| read_mdp(&t, &s)))
            .map_err(|e| e.to_string())
    }

    const T: &str =
        "state,action,next_state,probability\n0,0,0,1\n0,1,1,1\n1,0,1,0.5\n1,0,0,0.5\n1,1,1,1\n";
    const S: &str = "state,probability\n0,1\n";

    #[test]
    fn a_good_folder_reads() {
        let m = mdp(T, S).unwrap();
        assert_eq!((m.num_states(), m.num_actions()), (2, 2));
        assert_eq!(m.start(), &[1.0, 0.0]);
        let f = read_features(&csv("features.csv", "state,f0\n0,1\n1,2\n"), 2, 2).unwrap();
        assert_eq!(f.phi(3), vec![2.0]);
        let f = read_features(
            &csv(
                "features.csv",
                "state,action,f0\n0,0,1\n0,1,0\n1,0,0\n1,1,3\n",
            ),
            2,
            2,
        )
        .unwrap();
        assert_eq!(f.phi(3), vec![3.0]);
        let d = read_demonstrations(
            &csv(
                "d.csv",
                "episode,t,state,action\n0,0,0,1\n0,1,1,1\n1,0,0,0\n",
            ),
            2,
            2,
        )
        .unwrap();
        assert_eq!(d, vec![vec![(0, 1), (1, 1)], vec![(0, 0)]]);
    }

    #[test]
    fn every_bad_transition_file_is_named_with_its_line() {
        let h = "state,action,next_state,probability\n";
        let cases = [
            (
                "state,action,next,probability\n0,0,0,1\n",
                "transitions.csv:1: wrong header: expected `state,action,next_state,probability`, found `state,action,next,probability`",
            ),
            (
                &format!("{h}0,0,0\n"),
                "transitions.csv:2: expected 4 fields (state,action,next_state,probability), found 3",
            ),
            (
                &format!("{h}0,0,0,NaN\n"),
                "transitions.csv:2: field `probability`: expected a finite number, found `NaN`",
            ),
            (
                &format!("{h}0,0,0,inf\n"),
                "transitions.csv:2: field `probability`: expected a finite number, found `inf`",
            ),
            (
                &format!("{h}0,0,0,x\n"),
                "transitions.csv:2: field `probability`: expected a number, found `x`",
            ),
            (
                &format!("{h}0,0,0,1.5\n"),
                "transitions.csv:2: field `probability`: 1.5 is not in [0, 1]",
            ),
            (
                &format!("{h}0,0,0,0.5\n0,0,1,0.4\n1,0,1,1\n"),
                "transitions.csv:2: probabilities of state 0 action 0 sum to 0.9, not 1 (tolerance 0.000000001)",
            ),
            (
                &format!("{h}0,0,0,1\n0,1,1,1\n1,1,1,1\n"),
                "transitions.csv: state 1 has no transitions for action 0 (every state needs every action)",
            ),
            (
                &format!("{h}0,0,0,0.5\n0,0,0,0.5\n"),
                "transitions.csv:3: state 0 action 0 next_state 0 appears twice",
            ),
            (h, "transitions.csv: no transitions (only a header)"),
        ];
        for (text, want) in cases {
            assert_eq!(mdp(text, S).unwrap_err(), want);
        }
    }

    #[test]
    fn bad_start_feature_and_demonstration_files_are_refused() {
        assert_eq!(
            mdp(T, "state,probability\n0,0.5\n").unwrap_err(),
            "start.csv: start probabilities sum to 0.5, not 1 (tolerance 0.000000001)"
        );
        assert_eq!(
            mdp(T, "state,probability\n2,1\n").unwrap_err(),
            "start.csv:2: field `state`: 2 is out of range (expected 0..2)"
        );
        assert_eq!(
            mdp(T, "").unwrap_err(),
            "start.csv: empty file (expected a header row)"
        );
        let feat = |t: &str| {
            read_features(&csv("features.csv", t), 2, 2)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        assert_eq!(
            feat("state,f0\n0,1\n").unwrap_err(),
            "features.csv: state 1 has no features (every state needs a row)"
        );
        assert_eq!(
            feat("state,f0\n0,1\n0,2\n").unwrap_err(),
            "features.csv:3: state 0 appears twice"
        );
        assert_eq!(
            feat("state\n0\n").unwrap_err(),
            "features.csv:1: wrong header: expected `state,f0,f1,...` or `state,action,f0,f1,...`, found `state`"
        );
        assert_eq!(
            feat("state,f0\n0,1\n1,nan\n").unwrap_err(),
            "features.csv:3: field `f0`: expected a finite number, found `nan`"
        );
        let demo = |t: &str| {
            read_demonstrations(&csv("d.csv", t), 2, 2)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        assert_eq!(
            demo("episode,t,state,action\n0,1,0,0\n").unwrap_err(),
            "d.csv:2: field `t`: episode 0 must start at t = 0, found 1"
        );
        assert_eq!(
            demo("episode,t,state,action\n0,0,0,2\n").unwrap_err(),
            "d.csv:2: field `action`: 2 is out of range (expected 0..2)"
        );
        assert_eq!(
            demo("episode,t,state,action\n0,0,0,0\n1,0,0,0\n0,1,0,0\n").unwrap_err(),
            "d.csv:4: episode 0 appears again after another episode (rows of an episode must be together)"
        );
        assert_eq!(
            demo("episode,t,state,action\n").unwrap_err(),
            "d.csv: no demonstration steps (only a header)"
        );
        let rew = |t: &str| {
            read_reward(&csv("r.csv", t), 2, 2)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        assert_eq!(
            rew("state,action,reward\n0,0,1\n0,0,2\n").unwrap_err(),
            "r.csv:3: state 0 action 0 appears twice"
        );
        assert_eq!(
            rew("state,action,reward\n").unwrap_err(),
            "r.csv: no rewards (only a header; list at least one pair, unlisted pairs have reward 0)"
        );
        assert_eq!(
            rew("state,action,reward\n0,0,-inf\n").unwrap_err(),
            "r.csv:2: field `reward`: expected a finite number, found `-inf`"
        );
    }

    #[test]
    fn demonstrations_read_in_linear_time_and_within_their_budget() {
        use std::fmt::Write as _;
        // 320,000 one-step episodes (4 MB) took 55 s with a scan per new episode.
        let mut text = String::from("episode,t,state,action\n");
        for e in 0..320_000 {
            writeln!(text, "{e},0,0,0").unwrap();
        }
        let start = std::time::Instant::now();
        let d = read_demonstrations(&csv("d.csv", &text), 2, 2).unwrap();
        assert_eq!(d.len(), 320_000);
        assert!(start.elapsed().as_secs_f64() < 5.0, "{:?}", start.elapsed());
        // One more episode than the budget is refused at its line.
        let mut text = String::from("episode,t,state,action\n");
        for e in 0..=MAX_EPISODES {
            writeln!(text, "{e},0,0,0").unwrap();
        }
        let e = read_demonstrations(&csv("d.csv", &text), 2, 2).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "d.csv:{}: more than the limit of 1000000 episodes",
                MAX_EPISODES + 2
            )
        );
    }

    #[test]
    fn a_written_gridworld_reads_back_as_the_same_mdp() {
        let dir = tempfile::tempdir().unwrap();
        let grid = crate::eval::ground_truth::slippery_gridworld(7, 0.3, 2).unwrap();
        write_mdp(dir.path(), &grid.mdp).unwrap();
        assert_eq!(read_folder(dir.path()).unwrap().mdp, grid.mdp);
    }

    #[test]
    fn the_exported_highway_reads_back_as_the_same_mdp() {
        use hwirl_core::start::StartDistances;
        let traffic = TrafficModel::DEFAULT;
        let spread = StartModel::new([0.0, 0.25, 0.5, 0.25, 0.0], StartDistances::Stationary);
        let fixed = StartModel::in_lane(
            hwirl_core::highway::Lane::Right,
            StartDistances::Fixed([9, 3, 0]),
        );
        for start in [spread.unwrap(), fixed.unwrap()] {
            let dir = tempfile::tempdir().unwrap();
            write_highway(dir.path(), &traffic, &start).unwrap();
            let folder = read_folder(dir.path()).unwrap();
            assert_eq!(
                folder.mdp,
                SparseMdp::from_highway_with_start(&traffic, &start)
            );
        }
        let dir = tempfile::tempdir().unwrap();
        write_highway(dir.path(), &traffic, &StartModel::DEFAULT).unwrap();
        let folder = read_folder(dir.path()).unwrap();
        assert_eq!(folder.mdp, SparseMdp::from_highway(&traffic));
        let f = folder.features.unwrap();
        assert_eq!(f.k(), HIGHWAY_FEATURES.len());
        let s = State::new(hwirl_core::highway::Lane::Left, [0, 9, 9]).unwrap();
        let pair = usize::from(s.index()) * ACTIONS + 3;
        assert_eq!(f.phi(pair), highway_state_features(s).to_vec());
    }
}
