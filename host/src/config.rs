//! Experiment settings as data: the TOML form of [`ExperimentConfig`], the one place every
//! setting of an experiment lives.
//!
//! A configuration file holds any subset of the settings (the rest keep their documented
//! defaults); `--set KEY=VALUE` overrides one of them by its dotted key; every run writes
//! the complete configuration it ran with as `config.toml` into its output folder, and
//! reading that file back runs the same experiment. The TOML is parsed by the `toml`
//! crate (the format's maintained Rust implementation, with spans for error lines) into
//! the serde types of the settings, which refuse unknown keys (`deny_unknown_fields`);
//! [`validate`] then checks every range. Every error is one line naming the key, and for
//! a file its line.
//!
//! ```
//! use hwirl::{ExperimentConfig, apply_set, config_toml, parse_config};
//!
//! let config = parse_config("gamma = 0.99\n[traffic]\np = [0.1, 0.2, 0.3]\n", None).unwrap();
//! assert_eq!(config.gamma, 0.99);
//! let config = apply_set(&config, "demo_steps=600").unwrap();
//! assert_eq!(config.demo_steps, 600);
//! // The whole configuration round-trips through its TOML form.
//! assert_eq!(parse_config(&config_toml(&config), None).unwrap(), config);
//! // Errors name the key (and, in a file, the line).
//! let e = parse_config("seed = 1\ngamma = 1.5\n", None).unwrap_err();
//! assert_eq!(e.to_string(), "line 2: gamma: must be in [0, 1), got 1.5");
//! assert!(apply_set(&ExperimentConfig::default(), "gama=0.9").unwrap_err().to_string().contains("gama"));
//! ```

use std::fmt;
use std::path::{Path, PathBuf};

use hwirl_core::highway::{LaneTraffic, TrafficModel};
use hwirl_core::style::Style;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::experiment::ExperimentConfig;
use crate::io::files::{read_to_string, write_bytes_atomically};

/// The name of the configuration file every run writes into its output folder.
pub const CONFIG_FILE: &str = "config.toml";

/// A configuration that could not be read: where (a file and line, or a `--set`) and what,
/// naming the key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct ConfigError {
    /// Where the bad setting came from.
    pub origin: Origin,
    /// The dotted key, where one is known.
    pub key: Option<String>,
    /// What is wrong.
    pub problem: String,
}

/// Where a setting came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// A configuration file (`None`: a string without a file name), and the 1-based line.
    File {
        /// The file.
        file: Option<PathBuf>,
        /// The line, where known.
        line: Option<usize>,
    },
    /// A command-line option, as given (`--set gamma=1.5`, `--vary gamma=0.9`).
    Option(String),
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.origin {
            Origin::File { file, line } => {
                let mut sep = "";
                if let Some(file) = file {
                    write!(f, "{}", file.display())?;
                    sep = ":";
                }
                match (line, file) {
                    (Some(line), Some(_)) => write!(f, "{sep}{line}: ")?,
                    (Some(line), None) => write!(f, "line {line}: ")?,
                    (None, Some(_)) => write!(f, ": ")?,
                    (None, None) => {}
                }
            }
            Origin::Option(option) => write!(f, "{option}: ")?,
        }
        match &self.key {
            Some(key) => write!(f, "{key}: {}", self.problem),
            None => write!(f, "{}", self.problem),
        }
    }
}

/// A set of driving styles (the test styles held out of the PCA basis), written as a list
/// of short names (`["LM3", "RM3"]`; in `--set`, `LM3,RM3`).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct StyleSet(u32);

impl StyleSet {
    /// No style.
    pub const EMPTY: StyleSet = StyleSet(0);

    /// The paper's test styles, LM3 and RM3 ([`Style::is_test_style`]).
    pub fn paper() -> StyleSet {
        Style::ALL
            .into_iter()
            .filter(|s| s.is_test_style())
            .collect()
    }

    fn bit(style: Style) -> u32 {
        let i = Style::ALL.iter().position(|&s| s == style).unwrap_or(0);
        1 << i
    }

    /// Whether `style` is in the set.
    pub fn contains(self, style: Style) -> bool {
        self.0 & StyleSet::bit(style) != 0
    }

    /// How many styles the set holds.
    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Its styles, in Table 1 order.
    pub fn styles(self) -> impl Iterator<Item = Style> {
        Style::ALL.into_iter().filter(move |&s| self.contains(s))
    }
}

impl Default for StyleSet {
    fn default() -> Self {
        StyleSet::paper()
    }
}

impl FromIterator<Style> for StyleSet {
    fn from_iter<I: IntoIterator<Item = Style>>(iter: I) -> Self {
        StyleSet(iter.into_iter().fold(0, |m, s| m | StyleSet::bit(s)))
    }
}

impl fmt::Debug for StyleSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list()
            .entries(self.styles().map(Style::name))
            .finish()
    }
}

impl Serialize for StyleSet {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.styles().map(Style::name))
    }
}

impl<'de> Deserialize<'de> for StyleSet {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        /// A list of names, or one string of comma-separated names.
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Names {
            List(Vec<String>),
            One(String),
        }
        let names = match Names::deserialize(d)? {
            Names::List(v) => v,
            Names::One(s) if s.trim().is_empty() => Vec::new(),
            Names::One(s) => s.split(',').map(str::to_owned).collect(),
        };
        names
            .iter()
            .map(|n| {
                Style::from_name(n).ok_or_else(|| {
                    serde::de::Error::custom(format!(
                        "unknown style {n:?} (`hwirl styles` lists them)"
                    ))
                })
            })
            .collect()
    }
}

/// What a run writes besides its report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputOptions {
    /// Draw one time-space strip per style beside its learned policy (`reproduce`).
    pub strips: bool,
    /// Export a signed image of every learned policy of the first seed (`reproduce`).
    pub images: bool,
}

impl Default for OutputOptions {
    fn default() -> Self {
        OutputOptions {
            strips: true,
            images: true,
        }
    }
}

/// The traffic model in a configuration: `p` (arrival) and `v` (closing) per road lane
/// 1, 2, 3, each in `(0, 1]` ([`TrafficModel::new`] checks them).
pub(crate) mod traffic {
    use super::*;

    /// A missing `p` or `v` keeps the default model's.
    #[derive(Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Lanes {
        p: [f64; 3],
        v: [f64; 3],
    }

    impl From<&TrafficModel> for Lanes {
        fn from(t: &TrafficModel) -> Lanes {
            let lanes = t.lanes();
            Lanes {
                p: lanes.map(|l| l.arrival),
                v: lanes.map(|l| l.closing),
            }
        }
    }

    impl Default for Lanes {
        fn default() -> Lanes {
            Lanes::from(&TrafficModel::DEFAULT)
        }
    }

    pub(crate) fn serialize<S: Serializer>(t: &TrafficModel, s: S) -> Result<S::Ok, S::Error> {
        Lanes::from(t).serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<TrafficModel, D::Error> {
        let Lanes { p, v } = Lanes::deserialize(d)?;
        let lanes = [0, 1, 2].map(|k| LaneTraffic {
            arrival: p[k],
            closing: v[k],
        });
        TrafficModel::new(lanes).map_err(|e| {
            serde::de::Error::custom(format!("{e} (p and v per road lane must be in (0, 1])"))
        })
    }
}

/// The complete configuration as TOML (what `config.toml` holds).
pub fn config_toml(config: &ExperimentConfig) -> String {
    // Every field is a number, a string, a list or a table of those: cannot fail.
    toml::to_string(config).unwrap_or_default()
}

/// Write `config.toml` into `dir`, atomically.
///
/// # Errors
/// The write error.
pub fn write_config(dir: &Path, config: &ExperimentConfig) -> std::io::Result<()> {
    write_bytes_atomically(&dir.join(CONFIG_FILE), config_toml(config).as_bytes())
}

/// The 1-based line of byte `offset` of `source`.
fn line_of(source: &str, offset: usize) -> usize {
    source
        .get(..offset.min(source.len()))
        .map_or(0, |s| s.matches('\n').count())
        + 1
}

/// The dotted key a line of a TOML file sets: the last `[table]` header above it and the
/// text before its `=` (`None` on a line that sets nothing).
fn key_at_line(source: &str, line: usize) -> Option<String> {
    let mut table = String::new();
    for (i, text) in source.lines().enumerate() {
        let text = text.trim();
        if i + 1 == line {
            if text.starts_with('[') {
                return Some(text.trim_matches(['[', ']', ' ']).to_owned());
            }
            let (key, _) = text.split_once('=')?;
            let key = key.trim().trim_matches('"');
            return Some(if table.is_empty() {
                key.to_owned()
            } else {
                format!("{table}.{key}")
            });
        }
        if text.starts_with('[') {
            table = text.trim_matches(['[', ']', ' ']).to_owned();
        }
    }
    None
}

/// The 1-based line that sets dotted `key` in a TOML file, if one does
/// (or, failing that, the line of the table holding it).
fn line_of_key(source: &str, key: &str) -> Option<usize> {
    let lines = 1..=source.lines().count();
    let set_by = |line: usize, exact: bool| {
        key_at_line(source, line)
            .is_some_and(|k| k == key || (!exact && key.starts_with(&format!("{k}."))))
    };
    lines
        .clone()
        .find(|&line| set_by(line, true))
        .or_else(|| lines.clone().find(|&line| set_by(line, false)))
}

/// Parse a configuration from TOML text (`file` names it in errors): missing settings keep
/// their defaults; unknown keys, wrong types and out-of-range values are errors naming the
/// key and its line.
///
/// # Errors
/// [`ConfigError`] at the offending line.
pub fn parse_config(source: &str, file: Option<&Path>) -> Result<ExperimentConfig, ConfigError> {
    let origin = |line| Origin::File {
        file: file.map(Path::to_path_buf),
        line,
    };
    let config: ExperimentConfig = toml::from_str(source).map_err(|e| {
        let line = e.span().map(|s| line_of(source, s.start));
        ConfigError {
            origin: origin(line),
            key: line.and_then(|l| key_at_line(source, l)),
            problem: e.message().trim().replace('\n', " "),
        }
    })?;
    validate(&config).map_err(|(key, problem)| ConfigError {
        origin: origin(line_of_key(source, key)),
        key: Some(key.to_owned()),
        problem,
    })?;
    Ok(config)
}

/// Read a configuration file ([`parse_config`]); a file that sets no key is refused.
///
/// # Errors
/// [`ConfigError`] naming the file, line and key.
pub fn read_config(path: &Path) -> Result<ExperimentConfig, ConfigError> {
    let source = read_to_string(path).map_err(|e| ConfigError {
        origin: Origin::File {
            file: Some(path.to_path_buf()),
            line: None,
        },
        key: None,
        problem: e.problem,
    })?;
    // An empty file (or one of comments only) is valid TOML, but as `--config` it is
    // more likely the wrong file than a wish for the defaults, which need no file.
    if source.parse::<toml::Table>().is_ok_and(|t| t.is_empty()) {
        return Err(ConfigError {
            origin: Origin::File {
                file: Some(path.to_path_buf()),
                line: None,
            },
            key: None,
            problem: "sets no key (for the defaults, leave out --config)".to_owned(),
        });
    }
    parse_config(&source, Some(path))
}

/// A value as written after `=` in `--set`: a TOML value (`0.99`, `"x"`, `[1, 2]`), a
/// comma list of them (`0.2,0.3,0.4`), or else a bare string (`maxent`).
pub fn parse_value(text: &str) -> toml::Value {
    let parse = |t: &str| {
        format!("v = {t}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut table| table.remove("v"))
    };
    let text = text.trim();
    if let Some(v) = parse(text) {
        return v;
    }
    if text.contains(',') {
        if let Some(v) = parse(&format!("[{text}]")) {
            return v;
        }
        return toml::Value::Array(text.split(',').map(parse_value).collect());
    }
    toml::Value::String(text.to_owned())
}

/// The values of a sweep's `KEY=V1,V2,...` list: `0.9,0.95` is two numbers,
/// `[0.1,0.2,0.3],[0.2,0.3,0.4]` two lists, `projection,maxent` two strings.
pub fn parse_values(text: &str) -> Vec<toml::Value> {
    let text = text.trim();
    if let Ok(mut table) = format!("v = [{text}]").parse::<toml::Table>()
        && let Some(toml::Value::Array(values)) = table.remove("v")
    {
        return values;
    }
    text.split(',').map(parse_value).collect()
}

/// Split `KEY=VALUE` at its first `=`.
///
/// # Errors
/// A message when there is no `=` or no key.
pub fn split_set(set: &str) -> Result<(&str, &str), String> {
    match set.split_once('=') {
        Some((key, value)) if !key.trim().is_empty() => Ok((key.trim(), value)),
        _ => Err(format!("expected KEY=VALUE, got {set:?}")),
    }
}

/// `config` with dotted `key` set to `value`, checked as a file would be; `origin` is the
/// command-line option it came from, for errors (`--set gamma=0.9`).
///
/// # Errors
/// [`ConfigError`] naming the option and the key.
pub fn set_value(
    config: &ExperimentConfig,
    key: &str,
    value: toml::Value,
    origin: &str,
) -> Result<ExperimentConfig, ConfigError> {
    let err = |key: &str, problem: String| ConfigError {
        origin: Origin::Option(origin.to_owned()),
        key: Some(key.to_owned()),
        problem,
    };
    let mut table = toml::Table::try_from(config).map_err(|e| err(key, e.to_string()))?;
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    let (last, path) = parts
        .split_last()
        .ok_or_else(|| err(key, "empty key".into()))?;
    let mut at = &mut table;
    for (i, part) in path.iter().enumerate() {
        let entry = at
            .entry((*part).to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        at = entry.as_table_mut().ok_or_else(|| {
            err(
                key,
                format!("{} is a setting, not a table", parts[..=i].join(".")),
            )
        })?;
    }
    at.insert((*last).to_owned(), value);
    let config: ExperimentConfig = table
        .try_into()
        .map_err(|e: toml::de::Error| err(key, e.message().trim().replace('\n', " ")))?;
    validate(&config).map_err(|(k, problem)| err(k, problem))?;
    Ok(config)
}

/// `config` with one `KEY=VALUE` override applied ([`set_value`] of [`parse_value`]).
///
/// # Errors
/// [`ConfigError`] naming the override and the key.
pub fn apply_set(config: &ExperimentConfig, set: &str) -> Result<ExperimentConfig, ConfigError> {
    let origin = format!("--set {set}");
    let (key, value) = split_set(set).map_err(|problem| ConfigError {
        origin: Origin::Option(origin.clone()),
        key: None,
        problem,
    })?;
    set_value(config, key, parse_value(value), &origin)
}

/// A configuration from an optional file and `KEY=VALUE` overrides applied in order.
///
/// # Errors
/// [`ConfigError`] of the file or of the first bad override.
pub fn load_config(file: Option<&Path>, sets: &[String]) -> Result<ExperimentConfig, ConfigError> {
    let mut config = match file {
        Some(path) => read_config(path)?,
        None => ExperimentConfig::default(),
    };
    for set in sets {
        config = apply_set(&config, set)?;
    }
    Ok(config)
}

/// Check every range of a configuration: `Err((key, problem))` for the first value out of
/// range.
///
/// # Errors
/// The dotted key and what is wrong with its value.
pub fn validate(c: &ExperimentConfig) -> Result<(), (&'static str, String)> {
    fn check(
        ok: bool,
        key: &'static str,
        rule: &str,
        got: impl fmt::Display,
    ) -> Result<(), (&'static str, String)> {
        if ok {
            Ok(())
        } else {
            Err((key, format!("must be {rule}, got {got}")))
        }
    }
    let positive = |x: f64| x.is_finite() && x > 0.0;
    check((0.0..1.0).contains(&c.gamma), "gamma", "in [0, 1)", c.gamma)?;
    check(c.seeds >= 1, "seeds", "at least 1", c.seeds)?;
    check(c.demo_steps > 0, "demo_steps", "at least 1", c.demo_steps)?;
    check(
        c.demos_per_style > 0,
        "demos_per_style",
        "at least 1",
        c.demos_per_style,
    )?;
    check(
        (0.0..=1.0).contains(&c.demo_noise),
        "demo_noise",
        "in [0, 1]",
        c.demo_noise,
    )?;
    check(c.eval_steps > 0, "eval_steps", "at least 1", c.eval_steps)?;
    let basis = Style::ALL.len() - c.test_styles.len();
    check(
        basis >= 2,
        "test_styles",
        "at most 17 styles (the PCA needs two)",
        c.test_styles.len(),
    )?;
    let share = c.pca.variance_share;
    check(
        share > 0.0 && share <= 1.0,
        "pca.variance_share",
        "in (0, 1]",
        share,
    )?;
    let irl = &c.learn.irl;
    check(
        positive(irl.epsilon),
        "learn.irl.epsilon",
        "positive",
        irl.epsilon,
    )?;
    check(
        irl.max_iterations > 0,
        "learn.irl.max_iterations",
        "at least 1",
        irl.max_iterations,
    )?;
    check(
        positive(irl.vi_tolerance),
        "learn.irl.vi_tolerance",
        "positive",
        irl.vi_tolerance,
    )?;
    check(
        positive(irl.occupancy_tolerance),
        "learn.irl.occupancy_tolerance",
        "positive",
        irl.occupancy_tolerance,
    )?;
    let m = &c.learn.maxent;
    check(
        positive(m.gradient_tolerance),
        "learn.maxent.gradient_tolerance",
        "positive",
        m.gradient_tolerance,
    )?;
    check(
        m.max_iterations > 0,
        "learn.maxent.max_iterations",
        "at least 1",
        m.max_iterations,
    )?;
    check(
        m.max_evaluations > 0,
        "learn.maxent.max_evaluations",
        "at least 1",
        m.max_evaluations,
    )?;
    check(m.memory > 0, "learn.maxent.memory", "at least 1", m.memory)?;
    check(
        m.l2.is_finite() && m.l2 >= 0.0,
        "learn.maxent.l2",
        "finite and at least 0",
        m.l2,
    )?;
    check(
        positive(m.soft_vi_tolerance),
        "learn.maxent.soft_vi_tolerance",
        "positive",
        m.soft_vi_tolerance,
    )?;
    check(
        positive(m.occupancy_tolerance),
        "learn.maxent.occupancy_tolerance",
        "positive",
        m.occupancy_tolerance,
    )?;
    let w = &c.learn.mwal;
    check(
        w.iterations > 0,
        "learn.mwal.iterations",
        "at least 1",
        w.iterations,
    )?;
    if let Some(beta) = w.beta {
        check(
            beta > 0.0 && beta < 1.0,
            "learn.mwal.beta",
            "in (0, 1)",
            beta,
        )?;
    }
    check(
        positive(w.vi_tolerance),
        "learn.mwal.vi_tolerance",
        "positive",
        w.vi_tolerance,
    )?;
    check(
        positive(w.occupancy_tolerance),
        "learn.mwal.occupancy_tolerance",
        "positive",
        w.occupancy_tolerance,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_round_trip_through_toml() {
        let c = ExperimentConfig::default();
        let text = config_toml(&c);
        assert_eq!(parse_config(&text, None).unwrap(), c);
        assert_eq!(parse_config("", None).unwrap(), c);
        assert!(text.contains("gamma = 0.999"), "{text}");
        assert!(text.contains("test_styles = [\"LM3\", \"RM3\"]"), "{text}");
    }

    #[test]
    fn every_setting_round_trips() {
        let mut c = ExperimentConfig::default();
        for set in [
            "seed=7",
            "seeds=3",
            "gamma=0.95",
            "demo_steps=600",
            "demos_per_style=3",
            "demo_noise=0.1",
            "eval_steps=500",
            "test_styles=LM3",
            "learner=maxent",
            "traffic.p=0.1,0.2,0.3",
            "traffic.v=[0.4, 0.5, 0.6]",
            "pca.variance_share=0.99",
            "learn.irl.epsilon=0.02",
            "learn.irl.max_iterations=10",
            "learn.maxent.l2=0.1",
            "learn.mwal.beta=0.5",
            "output.strips=false",
        ] {
            c = apply_set(&c, set).unwrap_or_else(|e| panic!("{e}"));
        }
        assert_eq!(c.seed, 7);
        assert_eq!(c.demos_per_style, 3);
        assert_eq!(c.test_styles, [Style::LM3].into_iter().collect());
        assert_eq!(c.learner.name(), "maxent");
        assert_eq!(c.traffic.lanes()[2].arrival, 0.3);
        assert_eq!(c.traffic.lanes()[0].closing, 0.4);
        assert_eq!(c.learn.mwal.beta, Some(0.5));
        assert!(!c.output.strips);
        assert_eq!(parse_config(&config_toml(&c), None).unwrap(), c);
    }

    #[test]
    fn file_errors_name_the_key_and_line() {
        let e = |s: &str| {
            parse_config(s, Some(Path::new("c.toml")))
                .unwrap_err()
                .to_string()
        };
        let unknown = e("seed = 1\n\n[learn.irl]\nepsilonn = 0.1\n");
        assert!(
            unknown.starts_with("c.toml:4: learn.irl.epsilonn: unknown field `epsilonn`"),
            "{unknown}"
        );
        let wrong = e("seed = 1\ndemo_steps = \"many\"\n");
        assert!(
            wrong.starts_with("c.toml:2: demo_steps: invalid type"),
            "{wrong}"
        );
        assert_eq!(
            e("[pca]\nvariance_share = 0\n"),
            "c.toml:2: pca.variance_share: must be in (0, 1], got 0"
        );
        assert_eq!(
            e("demo_steps = 0\n"),
            "c.toml:1: demo_steps: must be at least 1, got 0"
        );
        let p = e("[traffic]\np = [0.2, 1.5, 0.3]\n");
        assert!(
            p.contains("arrival probability of lane 2 must be in (0, 1]"),
            "{p}"
        );
        assert!(!e("gamma = 1\n").contains('\n'));
        let syntax = e("gamma = = 1\n");
        assert!(
            syntax.starts_with("c.toml:1:") && !syntax.contains('\n'),
            "{syntax}"
        );
    }

    #[test]
    fn set_errors_name_the_key() {
        let c = ExperimentConfig::default();
        let e = |s: &str| apply_set(&c, s).unwrap_err().to_string();
        assert_eq!(
            e("gamma=1.5"),
            "--set gamma=1.5: gamma: must be in [0, 1), got 1.5"
        );
        assert!(e("gama=0.9").starts_with("--set gama=0.9: gama: unknown field `gama`"));
        assert!(e("demo_noise=-0.1").contains("demo_noise: must be in [0, 1]"));
        assert!(e("learner=nope").contains("learner"));
        assert!(e("test_styles=XX").contains("unknown style"));
        assert!(e("gamma.x=1").contains("gamma is a setting, not a table"));
        assert!(e("gamma").contains("expected KEY=VALUE"));
        assert!(e("traffic.p=0.2,0.3").contains("traffic.p"));
    }

    #[test]
    fn values_parse_as_toml_lists_or_strings() {
        assert_eq!(parse_value("0.5"), toml::Value::Float(0.5));
        assert_eq!(parse_value("maxent"), toml::Value::String("maxent".into()));
        assert_eq!(parse_values("0.9,0.95").len(), 2);
        let lists = parse_values("[0.1,0.2,0.3],[0.2,0.3,0.4]");
        assert_eq!(lists.len(), 2);
        assert!(lists[0].is_array());
        assert_eq!(
            parse_values("projection,maxent")[1],
            toml::Value::String("maxent".into())
        );
    }
}
