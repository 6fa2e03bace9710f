//! Experiment settings as data, through the `hwirl` binary: every run writes the
//! `config.toml` it ran with, `--config` reads it back to the same figures, `--set` and
//! `--gamma` land in it, bad settings are one line naming the key, and `hwirl sweep` writes
//! its three files. The experiment is shrunk by `--set` (short drives, few iterations) so
//! that the whole file runs in seconds.

use std::path::Path;
mod common;

use common::hwirl;

/// Settings that make one seed of the experiment cheap.
const TINY: [&str; 6] = [
    "--set",
    "demo_steps=300",
    "--set",
    "eval_steps=200",
    "--set",
    "learn.irl.max_iterations=4",
];

fn run_ok(args: &[&str]) -> String {
    let (ok, out, err) = hwirl(args);
    assert!(ok, "hwirl {args:?} failed: {err}");
    out
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// report.json without its wall times (which differ from run to run).
fn report_without_times(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(&read(&dir.join("report.json"))).unwrap();
    v.as_object_mut().unwrap().remove("seconds_per_seed");
    v
}

#[test]
fn reproduce_from_its_own_config_toml_gives_the_same_figures() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    let s = |p: &Path| p.to_str().unwrap().to_owned();
    let mut first = vec!["reproduce", "--no-strips", "--no-images", "--seed", "3"];
    first.extend(TINY);
    let out_a = s(&a);
    first.extend(["--out", &out_a]);
    run_ok(&first);
    let config = a.join("config.toml");
    let text = read(&config);
    assert!(
        text.contains("seed = 3") && text.contains("demo_steps = 300"),
        "{text}"
    );
    assert!(text.contains("strips = false"), "{text}");

    let (config_s, out_b) = (s(&config), s(&b));
    run_ok(&["reproduce", "--config", &config_s, "--out", &out_b]);
    for file in [
        "config.toml",
        "table2.csv",
        "fig2-eigenvalues.svg",
        "fig3-similarity.svg",
    ] {
        assert_eq!(read(&a.join(file)), read(&b.join(file)), "{file} differs");
    }
    assert_eq!(report_without_times(&a), report_without_times(&b));
    assert!(!b.join("strips").exists() && !b.join("images").exists());

    // --gamma and --set land in the config.toml of the run, and --set wins over the file.
    let out_c = s(&c);
    run_ok(&[
        "reproduce",
        "--config",
        &config_s,
        "--gamma",
        "0.95",
        "--set",
        "demo_noise=0.1",
        "--set",
        "traffic.p=0.1,0.2,0.3",
        "--seed",
        "4",
        "--out",
        &out_c,
    ]);
    let text = read(&c.join("config.toml"));
    for line in [
        "gamma = 0.95",
        "demo_noise = 0.1",
        "p = [0.1, 0.2, 0.3]",
        "seed = 4",
        "demo_steps = 300",
    ] {
        assert!(text.contains(line), "`{line}` missing from\n{text}");
    }
    let report = report_without_times(&c);
    assert_eq!(report["config"]["gamma"], 0.95);
    assert_eq!(report["seeds"], serde_json::json!([4]));
}

/// The fingerprint of an image, as `hwirl inspect --json` reports it.
fn fingerprint(image: &Path) -> String {
    let json = run_ok(&["inspect", "--json", image.to_str().unwrap()]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    v["payload"]["fingerprint"]
        .as_str()
        .unwrap_or_else(|| panic!("no fingerprint in {json}"))
        .to_owned()
}

#[test]
fn a_start_setting_reproduces_from_its_config_toml_and_is_in_the_fingerprint() {
    let tmp = tempfile::tempdir().unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_owned();
    let (a, b, plain) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("plain"),
    );
    let key = tmp.path().join("keys");
    run_ok(&["keygen", "--out", &s(&key)]);
    let key = s(&key.join("hwirl.key"));
    let mut first = vec!["reproduce", "--no-strips", "--key", &key];
    first.extend(TINY);
    let mut plain_args = first.clone();
    let out_plain = s(&plain);
    plain_args.extend(["--out", &out_plain]);
    run_ok(&plain_args);
    let out_a = s(&a);
    first.extend([
        "--set",
        "start.lane=0,0.5,0,0.5,0",
        "--set",
        "start.distances=9,9,9",
        "--out",
        &out_a,
    ]);
    run_ok(&first);
    let config = a.join("config.toml");
    let text = read(&config);
    assert!(
        text.contains("[start]\nlane = [0.0, 0.5, 0.0, 0.5, 0.0]\ndistances = [9, 9, 9]\n"),
        "{text}"
    );
    assert!(
        read(&plain.join("config.toml"))
            .contains("[start]\nlane = 2\ndistances = \"stationary\"\n")
    );

    let (config_s, out_b) = (s(&config), s(&b));
    run_ok(&[
        "reproduce",
        "--config",
        &config_s,
        "--key",
        &key,
        "--out",
        &out_b,
    ]);
    for file in [
        "config.toml",
        "table2.csv",
        "fig2-eigenvalues.svg",
        "fig3-similarity.svg",
        "policies/LM3-modified.csv",
        "images/LM3-modified.hwi",
    ] {
        assert_eq!(
            std::fs::read(a.join(file)).unwrap(),
            std::fs::read(b.join(file)).unwrap(),
            "{file} differs"
        );
    }
    assert_eq!(report_without_times(&a), report_without_times(&b));
    assert_eq!(
        report_without_times(&a)["config"]["start"]["distances"],
        serde_json::json!([9, 9, 9])
    );
    // The start decides the demonstrations, so what was learned and the fingerprint.
    assert_ne!(read(&a.join("table2.csv")), read(&plain.join("table2.csv")));
    let image = "images/LM3-modified.hwi";
    assert_ne!(fingerprint(&a.join(image)), fingerprint(&plain.join(image)));

    // The exported MDP starts there too: lanes 1 and 3, no car in sight, half each.
    let mdp = tmp.path().join("mdp");
    run_ok(&["export-mdp", "--config", &config_s, "--out", &s(&mdp)]);
    assert_eq!(
        read(&mdp.join("start.csv")),
        "state,probability\n1999,0.5\n3999,0.5\n"
    );
}

#[test]
fn compare_runs_the_learners_of_its_config_file_unless_learner_flags_say_otherwise() {
    let tmp = tempfile::tempdir().unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_owned();
    let file = tmp.path().join("learners.toml");
    std::fs::write(
        &file,
        "demo_steps = 300\neval_steps = 200\n\n[learn.irl]\nmax_iterations = 4\n\n\
         [compare]\nlearners = [\"bc\", \"projection\"]\n",
    )
    .unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    run_ok(&["compare", "--config", &s(&file), "--out", &s(&a)]);
    let learners = |dir: &Path| {
        let v: serde_json::Value = serde_json::from_str(&read(&dir.join("compare.json"))).unwrap();
        v["learners"].clone()
    };
    assert_eq!(
        learners(&a),
        serde_json::json!(["projection-original", "projection-modified", "bc"])
    );
    let text = read(&a.join("config.toml"));
    assert!(
        text.contains("[compare]\nlearners = [\"projection\", \"bc\"]\n"),
        "{text}"
    );
    // --learner overrides the file, and is written into the run's config.toml.
    run_ok(&[
        "compare",
        "--config",
        &s(&file),
        "--learner",
        "bc",
        "--out",
        &s(&b),
    ]);
    assert_eq!(learners(&b), serde_json::json!(["bc"]));
    assert!(read(&b.join("config.toml")).contains("[compare]\nlearners = [\"bc\"]\n"));
}

#[test]
fn bad_settings_are_one_line_naming_the_key_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("bad.toml");
    let out = tmp.path().join("o");
    let out = out.to_str().unwrap();
    let f = file.to_str().unwrap();
    for (text, fragments) in [
        (
            "seed = 2\n\n[learn.irl]\nepsilom = 0.1\n",
            &["bad.toml:4:", "learn.irl.epsilom", "unknown field"][..],
        ),
        (
            "gamma = 1.0\n",
            &["bad.toml:1:", "gamma: must be in [0, 1), got 1"][..],
        ),
        (
            "demo_steps = 0\n",
            &["bad.toml:1:", "demo_steps: must be in 1..=1000000, got 0"][..],
        ),
        (
            "[traffic]\np = [0.2, 0.3]\nv = [0.3, 0.5, 0.7]\n",
            &["bad.toml:2:", "traffic.p"][..],
        ),
        (
            "demo_noise = \"lots\"\n",
            &["bad.toml:1:", "demo_noise", "invalid type"][..],
        ),
        (
            "[start]\nlane = 1\ndistances = [9, 9, 12]\n",
            &[
                "bad.toml:3:",
                "start.distances: the distance in road lane 3 must be in 0..=9",
            ][..],
        ),
        (
            "[compare]\nlearners = [\"projection\", \"qlearning\"]\n",
            &[
                "bad.toml:2:",
                "compare.learners: unknown learner `qlearning`",
            ][..],
        ),
    ] {
        std::fs::write(&file, text).unwrap();
        let (ok, _, err) = hwirl(&["reproduce", "--config", f, "--out", out]);
        assert!(!ok, "{text} was accepted");
        assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
        for frag in fragments {
            assert!(err.contains(frag), "`{err}` lacks `{frag}`");
        }
    }
    for (args, fragment) in [
        (
            &["train", "--style", "LN", "--gamma", "1.5", "--out", out][..],
            "--gamma 1.5: gamma: must be in [0, 1)",
        ),
        (
            &["compare", "--set", "learn.mwal.beta=2", "--out", out][..],
            "learn.mwal.beta: must be in (0, 1)",
        ),
        (
            &["sweep", "--vary", "demo_noise=0.1,1.5", "--out", out][..],
            "--vary demo_noise=1.5: demo_noise: must be in [0, 1]",
        ),
        (
            &["reproduce", "--set", "test_styles=LM3,XX", "--out", out][..],
            "unknown style",
        ),
        (
            &["reproduce", "--set", "start.lane=5", "--out", out][..],
            "--set start.lane=5: start.lane: must be a lane 0..=4 or five lane weights",
        ),
        (
            &[
                "train",
                "--style",
                "LN",
                "--set",
                "start.lane=0.5,0.5,0,0,0.5",
                "--out",
                out,
            ][..],
            "start.lane: the lane weights must sum to 1, got 1.5",
        ),
        (
            &[
                "export-mdp",
                "--set",
                "start.distances=9,9,10",
                "--out",
                out,
            ][..],
            "start.distances: the distance in road lane 3 must be in 0..=9",
        ),
        (
            &[
                "compare",
                "--set",
                "compare.learners=projection,nope",
                "--out",
                out,
            ][..],
            "--set compare.learners=projection,nope: compare.learners: unknown learner `nope`",
        ),
    ] {
        let (ok, _, err) = hwirl(args);
        assert!(!ok, "{args:?} was accepted");
        assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
        assert!(err.contains(fragment), "`{err}` lacks `{fragment}`");
    }
    assert!(!Path::new(out).exists(), "a refused run wrote output");
}

#[test]
fn a_tiny_sweep_writes_csv_json_svg_and_its_config() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("sweep");
    let d = dir.to_str().unwrap();
    let mut args = vec![
        "sweep",
        "--vary",
        "gamma=0.9,0.95",
        "--seeds",
        "1",
        "--out",
        d,
    ];
    args.extend(TINY);
    let text = run_ok(&args);
    assert!(
        text.contains("hwirl sweep over gamma (2 cells x 1 seeds"),
        "{text}"
    );
    let csv = read(&dir.join("sweep.csv"));
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 3, "{csv}");
    assert!(rows[0].starts_with("gamma,seeds,d_mean"), "{csv}");
    assert!(rows[2].starts_with("0.95,1,"), "{csv}");
    let json: serde_json::Value = serde_json::from_str(&read(&dir.join("sweep.json"))).unwrap();
    let cells = json["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 2);
    assert_eq!(cells[1]["config"]["gamma"], 0.95);
    assert_eq!(cells[1]["config"]["demo_steps"], 300);
    let mean = cells[0]["mean"]["modified"]["similarity_all"]["mean"]
        .as_f64()
        .unwrap();
    assert!((0.0..=1.0).contains(&mean));
    assert_eq!(
        cells[0]["tests"][0]["better"].as_u64().unwrap()
            + cells[0]["tests"][0]["worse"].as_u64().unwrap()
            + cells[0]["tests"][0]["ties"].as_u64().unwrap(),
        19
    );
    let svg = read(&dir.join("sweep.svg"));
    assert!(
        svg.contains("paper original 75.95%") && svg.contains("0.95\n</text>"),
        "svg lacks its labels"
    );
    assert!(read(&dir.join("config.toml")).contains("demo_steps = 300"));
}

/// Regression (issue 24 §2): `demo_steps`, `demos_per_style` and `seeds` had no upper
/// bound from a file or `--set` (memory grew without end) while `--seeds` refused over
/// 1000, and `hwirl sweep` started a grid of any size. Each count has one limit, checked
/// by the configuration's validation for every entry point, before any work; a sweep over
/// its limit of runs is refused up front, naming the product.
#[test]
fn every_count_has_one_limit_from_a_file_a_set_a_flag_and_a_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("big.toml");
    let f = file.to_str().unwrap();
    let out = tmp.path().join("o");
    let out = out.to_str().unwrap();
    for (text, fragment) in [
        (
            "seeds = 1001\n",
            "big.toml:1: seeds: must be in 1..=1000, got 1001",
        ),
        (
            "demos_per_style = 1001\n",
            "big.toml:1: demos_per_style: must be in 1..=1000, got 1001",
        ),
        (
            "demo_steps = 1000001\n",
            "big.toml:1: demo_steps: must be in 1..=1000000, got 1000001",
        ),
        (
            "eval_steps = 4000000000\n",
            "big.toml:1: eval_steps: must be in 1..=5000000, got 4000000000",
        ),
        (
            "demo_steps = 2000\ndemos_per_style = 1000\n",
            "demo_steps: demo_steps x demos_per_style = 2000000 is more than the limit of \
             1000000 demonstration steps per style",
        ),
    ] {
        std::fs::write(&file, text).unwrap();
        let (ok, _, err) = hwirl(&["reproduce", "--config", f, "--out", out]);
        assert!(!ok, "{text} was accepted");
        assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
        assert!(err.contains(fragment), "`{err}` lacks `{fragment}`");
    }
    let many: Vec<String> = (1..=11).map(|i| format!("0.{i:02}")).collect();
    let vary = format!("gamma={}", many.join(","));
    for (args, fragment) in [
        (
            &["reproduce", "--set", "seeds=1001", "--out", out][..],
            "--set seeds=1001: seeds: must be in 1..=1000, got 1001",
        ),
        (
            &["compare", "--set", "demos_per_style=5000", "--out", out][..],
            "demos_per_style: must be in 1..=1000, got 5000",
        ),
        (
            &["reproduce", "--seeds", "1001", "--out", out][..],
            "1..=1000",
        ),
        (
            &["sweep", "--vary", &vary, "--seeds", "1000", "--out", out][..],
            "a grid of 11 cells x 1000 seeds is 11000 runs, more than the limit of 10000 runs of a sweep",
        ),
    ] {
        let started = std::time::Instant::now();
        let (ok, _, err) = hwirl(args);
        assert!(!ok, "{args:?} was accepted");
        assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
        assert!(err.contains(fragment), "`{err}` lacks `{fragment}`");
        assert!(
            started.elapsed() < std::time::Duration::from_secs(30),
            "{args:?} worked before it refused"
        );
    }
    assert!(!Path::new(out).exists(), "a refused run wrote output");
}
