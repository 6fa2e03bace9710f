//! Vehicle logs (issue 28 §1): a log of hwirl's own simulator imported and fitted back to
//! the truth, malformed logs refused with a clear error, and the commands from a log to
//! a learned policy.

mod common;

use std::path::Path;

use hwirl::core::gap::GapGrid;
use hwirl::core::highway::{RoadLane, TrafficModel};
use hwirl::core::style::{Policy, Style};
use hwirl::folder::{CsvFile, read_demonstrations};
use hwirl::vehicle_log::fit::{TrafficFit, TransitionCounts};
use hwirl::vehicle_log::simulate::{
    FAR_TRAFFIC, SimulatedLogConfig, simulate_track, write_simulated_log,
};
use hwirl::vehicle_log::{import, quantize, read_log, write_imported};

fn truth() -> TrafficModel {
    TrafficModel::new(FAR_TRAFFIC).unwrap()
}

fn config(tracks: u64, rows: u64) -> SimulatedLogConfig {
    SimulatedLogConfig::far_traffic(tracks, rows, 11)
}

fn write_log(path: &Path, config: &SimulatedLogConfig) {
    let mut bytes = Vec::new();
    write_simulated_log(config, &mut bytes, &|| {}).unwrap();
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn a_simulated_log_imports_to_its_drives_and_fits_back_to_its_traffic() {
    let dir = tempfile::tempdir().unwrap();
    let log_path = dir.path().join("log.csv");
    let config = config(200, 301);
    write_log(&log_path, &config);
    let log = read_log(&log_path, &|_, _| {}).unwrap();
    assert_eq!((log.rows.len(), log.tracks), (200 * 301, 200));
    assert!((log.step_s.unwrap() - 0.1).abs() < 1e-12);

    // The demonstrations are the simulated states and actions, exactly, in the file too.
    let imported = import(&log, GapGrid::DEFAULT);
    let expected: Vec<Vec<(usize, usize)>> = (0..config.tracks)
        .map(|i| {
            let states = simulate_track(&config, i);
            states
                .windows(2)
                .map(|w| {
                    let a = Style::MB.action(w[0]);
                    assert_eq!(a.target(), w[1].lane());
                    (usize::from(w[0].index()), usize::from(a.index()))
                })
                .collect()
        })
        .collect();
    assert_eq!(imported.demonstrations, expected);
    let out = dir.path().join("imported");
    write_imported(&imported, &out).unwrap();
    let csv = CsvFile::read(&out.join("demonstrations.csv")).unwrap();
    assert_eq!(read_demonstrations(&csv, 5000, 5).unwrap(), expected);
    let episodes = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    assert_eq!(episodes.lines().count(), 201);
    assert!(episodes.lines().nth(200).unwrap() == "199,MB", "{episodes}");
    let tracks = std::fs::read_to_string(out.join("tracks.csv")).unwrap();
    assert_eq!(tracks.lines().nth(3), Some("2,2,0.0"));

    // Every transition is one the model expresses, and the fit is within 3 SE of the truth.
    let mut counts = TransitionCounts::default();
    for states in quantize(&log, GapGrid::DEFAULT) {
        counts.add_episode(&states);
    }
    let fit = TrafficFit::from_counts(counts);
    assert_eq!(fit.inexpressible_share(), 0.0);
    for k in RoadLane::ALL {
        let (lane, t) = (&fit.lanes[k.position()], truth().lane(k));
        assert_eq!(lane.transitions, 200 * 300);
        for (e, truth) in [(lane.arrival, t.arrival), (lane.closing, t.closing)] {
            assert!(e.trials > 1000, "{e:?}");
            assert!(
                (e.value - truth).abs() <= 3.0 * e.se,
                "lane {k:?}: {} +- {} against {truth}",
                e.value,
                e.se
            );
        }
    }
    let model = fit.model().unwrap();
    assert_ne!(model, TrafficModel::DEFAULT);
}

/// A log of two tracks whose second track has a gap of missing steps: three episodes, and
/// the split one's second part starts at its own time.
#[test]
fn missing_steps_split_a_track_into_two_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("log.csv");
    std::fs::write(
        &path,
        "track,t,lane,speed,gap1,rel1,gap2,rel2,gap3,rel3\n\
         3,0.5,2,30,,,,,,\n3,1.0,2,30,,,,,,\n\
         4,0.0,1,30,,,,,,\n4,0.5,2,30,,,,,,\n4,1.0,3,30,,,,,,\n4,2.5,3,30,,,,,,\n4,3.0,2,30,,,,,,\n",
    )
    .unwrap();
    let log = read_log(&path, &|_, _| {}).unwrap();
    assert_eq!(log.step_s, Some(0.5));
    let imported = import(&log, GapGrid::DEFAULT);
    assert_eq!(imported.demonstrations.len(), 3);
    assert_eq!(imported.demonstrations[1], vec![(1999, 2), (2999, 3)]);
    assert_eq!(imported.demonstrations[2], vec![(3999, 2)]);
    assert_eq!(imported.sources[2].track, 4);
    assert_eq!(imported.sources[2].t_start, 2.5);
    assert!(imported.styles.is_none());
}

#[test]
fn malformed_logs_are_refused_with_the_line_and_the_problem() {
    let header = "track,t,lane,speed,gap1,rel1,gap2,rel2,gap3,rel3,driver\n";
    let ok_row = "1,0.0,2,30,12,1,,,,,IDMVehicle\n";
    let cases: [(&str, String, &str); 10] = [
        (
            "bad lane",
            format!("{header}{ok_row}1,0.1,4,30,,,,,,,IDMVehicle\n"),
            ":3: field `lane`: expected a road lane 1, 2 or 3",
        ),
        (
            "off-road lane 0",
            format!("{header}1,0.0,0,30,,,,,,,IDMVehicle\n"),
            ":2: field `lane`: expected a road lane 1, 2 or 3",
        ),
        (
            "t going back",
            format!("{header}{ok_row}1,0.1,2,30,,,,,,,IDMVehicle\n1,0.0,2,30,,,,,,,IDMVehicle\n"),
            ":4: field `t`: 0 s is not after the track's previous row (0.1 s)",
        ),
        (
            "rel without gap",
            format!("{header}{ok_row}1,0.1,2,30,,,,2.5,,,IDMVehicle\n"),
            ":3: field `rel2`: a relative speed without a gap",
        ),
        (
            "gap without rel",
            format!("{header}{ok_row}1,0.1,2,30,,,,,40,,IDMVehicle\n"),
            ":3: field `rel3`: empty, but `gap3` names a vehicle ahead",
        ),
        (
            "wrong header",
            "track,t,lane,speed,gap1,rel1,gap2,rel2,gap3\n1,0,2,30,,,,,\n".to_owned(),
            ":1: wrong header: expected `track,t,lane,speed,gap1,rel1,gap2,rel2,gap3,rel3` (optionally `,driver` last)",
        ),
        (
            "driver changing",
            format!("{header}{ok_row}1,0.1,2,30,,,,,,,AggressiveVehicle\n"),
            ":3: field `driver`: track 1 changes driver from `IDMVehicle` to `AggressiveVehicle`",
        ),
        (
            "track coming back",
            format!("{header}{ok_row}2,0.0,2,30,,,,,,,IDMVehicle\n1,0.1,2,30,,,,,,,IDMVehicle\n"),
            ":4: track 1 appears again after another track",
        ),
        (
            "t off the grid",
            format!("{header}{ok_row}1,0.1,2,30,,,,,,,IDMVehicle\n1,0.25,2,30,,,,,,,IDMVehicle\n"),
            ":4: field `t`: 0.25 s is off the recording's grid of 0.1 s steps",
        ),
        (
            "gap not a number",
            format!("{header}1,0.0,2,30,far,1,,,,,IDMVehicle\n"),
            ":2: field `gap1`: expected a number, found `far`",
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (what, text, expected) in cases {
        let path = dir.path().join("bad.csv");
        std::fs::write(&path, text).unwrap();
        let e = read_log(&path, &|_, _| {}).unwrap_err().to_string();
        assert!(
            e.starts_with(&path.display().to_string()) && e.contains(expected),
            "{what}: {e}"
        );
    }
}

#[test]
fn import_log_then_fit_traffic_then_irl_learns_from_a_log() {
    use common::hwirl_in;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_log(&d.join("log.csv"), &config(40, 200));
    let (ok, out, err) = hwirl_in(d, &["import-log", "log.csv", "--out", "imported"]);
    assert!(ok, "{err}");
    assert!(
        out.contains("8000 rows, 40 tracks, step 0.1 s -> 40 episodes (7960 steps"),
        "{out}"
    );
    for f in [
        "demonstrations.csv",
        "tracks.csv",
        "episodes.csv",
        "import.json",
    ] {
        assert!(d.join("imported").join(f).is_file(), "{f}");
    }
    let (ok, out, err) = hwirl_in(d, &["fit-traffic", "log.csv", "--out", "traffic.toml"]);
    assert!(ok, "{err}");
    assert!(out.contains("all lanes: 0.0% of the transitions"), "{out}");
    let toml = std::fs::read_to_string(d.join("traffic.toml")).unwrap();
    assert!(
        toml.contains("[traffic]\np = [") && toml.contains("# lane 1: p = "),
        "{toml}"
    );
    let fitted = hwirl::config::read_config(&d.join("traffic.toml")).unwrap();
    assert_ne!(fitted.traffic, TrafficModel::DEFAULT);
    let table = std::fs::read_to_string(d.join("traffic-fit.csv")).unwrap();
    assert!(table.starts_with("lane,from,to,kind,count,observed,predicted\n1,0,8,arrival,"));
    let svg = std::fs::read_to_string(d.join("traffic-fit.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("3:9"));
    let (ok, _, err) = hwirl_in(
        d,
        &[
            "export-mdp",
            "--config",
            "traffic.toml",
            "--out",
            "highway-log",
        ],
    );
    assert!(ok, "{err}");
    let (ok, out, err) = hwirl_in(
        d,
        &[
            "irl",
            "--mdp",
            "highway-log",
            "--demos",
            "imported/demonstrations.csv",
            "--out",
            "irl-log",
        ],
    );
    assert!(ok, "{err}");
    assert!(d.join("irl-log/policy.csv").is_file(), "{out}");
    let policy = std::fs::read_to_string(d.join("irl-log/policy.csv")).unwrap();
    assert_eq!(
        policy.lines().count(),
        5001,
        "a header and one row per state"
    );
}
