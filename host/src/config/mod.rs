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
//! use hwirl::experiment::ExperimentConfig;
//! use hwirl::config::{apply_set, config_toml, parse_config};
//!
//! let config = parse_config("gamma = 0.99\n[traffic]\np = [0.1, 0.2, 0.3]\n", None).unwrap();
//! assert_eq!(config.gamma, 0.99);
//! let config = apply_set(&config, "demo_steps=600").unwrap();
//! assert_eq!(config.demo_steps, 600);
//! // The whole configuration round-trips through its TOML form.
//! assert_eq!(parse_config(&config_toml(&config).unwrap(), None).unwrap(), config);
//! // Errors name the key (and, in a file, the line).
//! let e = parse_config("seed = 1\ngamma = 1.5\n", None).unwrap_err();
//! assert_eq!(e.to_string(), "line 2: gamma: must be in [0, 1), got 1.5");
//! assert!(apply_set(&ExperimentConfig::default(), "gama=0.9").unwrap_err().to_string().contains("gama"));
//! ```
//!
//! | file | what it holds |
//! | --- | --- |
//! | this one | errors, the TOML text of a configuration, reading files and overrides |
//! | `keys` | which key a line of a file sets, and which line sets a key |
//! | `set` | `--set KEY=VALUE`: values from the command line, one key changed |
//! | `validate` | the range checks |

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::experiment::ExperimentConfig;
use crate::io::files::{InputError, read_to_string, write_bytes_atomically};

mod keys;
mod set;
mod validate;

use keys::{key_at_line, line_of, line_of_key};
pub use set::{NotKeyValue, apply_set, parse_value, parse_values, set_value, split_set};
pub use validate::validate;

/// The name of the configuration file every run writes into its output folder.
pub const CONFIG_FILE: &str = "config.toml";

/// A configuration that could not be read: where (a file and line, or a `--set`) and what,
/// naming the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct ConfigError {
    /// Where the bad setting came from.
    pub origin: Origin,
    /// The dotted key, where one is known.
    pub key: Option<String>,
    /// What is wrong.
    #[source]
    pub problem: Problem,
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
    /// A command-line option and its argument as given (`--set gamma=1.5`, `--vary
    /// gamma=0.9`).
    Option {
        /// The option: `--set`, or `--vary` for one value of a sweep.
        option: &'static str,
        /// Its argument (`gamma=1.5`).
        argument: String,
    },
}

/// What is wrong with a setting (the text after the key in a [`ConfigError`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Problem {
    /// The TOML parser refused the text, or a setting its value (an unknown field, a wrong
    /// type, an unknown learner or style, ...): its message, on one line. (Boxed: the
    /// parser's error is large, and configuration errors are returned by value.)
    #[error("{}", cut(&.0.message().trim().replace('\n', " "), 4 * SHOWN))]
    Toml(#[source] Box<toml::de::Error>),
    /// A number out of its range.
    #[error("must be {rule}, got {got}")]
    Range {
        /// The range, in words (`in [0, 1)`).
        rule: &'static str,
        /// The value.
        got: f64,
    },
    /// A count out of its range.
    #[error("must be {rule}, got {got}")]
    Count {
        /// The range, in words (`at least 1`).
        rule: &'static str,
        /// The count.
        got: usize,
    },
    /// A count outside its bounds (the limits of [`crate::io`]'s budget).
    #[error("must be in {min}..={max}, got {got}")]
    Bounds {
        /// The least value.
        min: u64,
        /// The largest value.
        max: u64,
        /// The value.
        got: u64,
    },
    /// `demo_steps x demos_per_style` over [`crate::io::MAX_DEMO_STEPS`].
    #[error(
        "demo_steps x demos_per_style = {product} is more than the limit of {limit} demonstration steps per style",
        limit = crate::io::MAX_DEMO_STEPS
    )]
    DemoSteps {
        /// The product.
        product: u64,
    },
    /// An empty list of learners.
    #[error("must be at least one learner (`hwirl learners` lists them), got none")]
    NoLearner,
    /// The configuration file could not be read (boxed, as [`Problem::Toml`]).
    #[error("{}", .0.problem)]
    Read(#[source] Box<InputError>),
    /// A configuration file that sets no key.
    #[error("sets no key (for the defaults, leave out --config)")]
    NoKey,
    /// A command-line override that is not `KEY=VALUE`.
    #[error(transparent)]
    NotKeyValue(#[from] NotKeyValue),
    /// A dotted key that goes through a setting (`gamma.x`): the part that is a setting.
    #[error("{0} is a setting, not a table")]
    NotATable(String),
    /// An override with an empty key.
    #[error("empty key")]
    EmptyKey,
    /// The configuration did not turn into a TOML table to change a key in.
    #[error("{0}")]
    Table(#[source] toml::ser::Error),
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
            Origin::Option { option, argument } => {
                write!(f, "{option} {}: ", cut(argument, SHOWN))?
            }
        }
        match &self.key {
            Some(key) => write!(f, "{}: {}", cut(key, SHOWN), self.problem),
            None => write!(f, "{}", self.problem),
        }
    }
}

/// Most characters of a user's key or argument an error repeats (the parser's message:
/// four times as many).
const SHOWN: usize = 80;

/// `text`, cut to `most` characters (an ellipsis and the length for the rest), so that a
/// long dotted key does not make a 10,000-character error line.
fn cut(text: &str, most: usize) -> std::borrow::Cow<'_, str> {
    match text.char_indices().nth(most) {
        None => text.into(),
        Some((end, _)) => {
            format!("{}... ({} characters)", &text[..end], text.chars().count()).into()
        }
    }
}

/// A configuration that does not serialize as TOML (no setting of hwirl's is such a
/// value today; the error keeps a future one from writing an empty `config.toml`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the configuration does not serialize as TOML: {0}")]
pub struct ConfigTomlError(#[source] toml::ser::Error);

/// The complete configuration as TOML (what `config.toml` holds).
///
/// # Errors
/// [`ConfigTomlError`] when a setting does not serialize as TOML.
pub fn config_toml(config: &ExperimentConfig) -> Result<String, ConfigTomlError> {
    to_toml(config)
}

/// `value` as TOML.
fn to_toml<T: Serialize + ?Sized>(value: &T) -> Result<String, ConfigTomlError> {
    toml::to_string(value).map_err(ConfigTomlError)
}

/// Write `config.toml` into `dir`, atomically.
///
/// # Errors
/// The write error, or a configuration that does not serialize (nothing is written).
pub fn write_config(dir: &Path, config: &ExperimentConfig) -> std::io::Result<()> {
    let text = config_toml(config).map_err(std::io::Error::other)?;
    write_bytes_atomically(&dir.join(CONFIG_FILE), text.as_bytes())
}

/// The configuration as TOML with one more top-level table, `key = value`, of another
/// reader (`hwirl sweep`'s `[sweep]`, its axes), which [`parse_config_beside`] gives back.
///
/// # Errors
/// [`ConfigTomlError`] when a setting or `value` does not serialize as TOML.
pub fn config_toml_beside<T: Serialize + ?Sized>(
    config: &ExperimentConfig,
    key: &str,
    value: &T,
) -> Result<String, ConfigTomlError> {
    let mut table = toml::Table::try_from(config).map_err(ConfigTomlError)?;
    table.insert(
        key.to_owned(),
        toml::Value::try_from(value).map_err(ConfigTomlError)?,
    );
    to_toml(&table)
}

/// Write `config.toml` into `dir` with only the top-level `keys` of the configuration (those
/// that apply to the command that ran: `hwirl irl` reads no highway setting), atomically.
/// Reading it back gives those settings and the defaults of the rest.
///
/// # Errors
/// The write error, or a configuration that does not serialize (nothing is written).
pub fn write_config_keys(
    dir: &Path,
    config: &ExperimentConfig,
    keys: &[&str],
) -> std::io::Result<()> {
    let text = config_toml_keys(config, keys).map_err(std::io::Error::other)?;
    write_bytes_atomically(&dir.join(CONFIG_FILE), text.as_bytes())
}

/// The TOML of the top-level `keys` of a configuration.
fn config_toml_keys(config: &ExperimentConfig, keys: &[&str]) -> Result<String, ConfigTomlError> {
    let mut table = toml::Table::try_from(config).map_err(ConfigTomlError)?;
    table.retain(|key, _| keys.contains(&key));
    to_toml(&table)
}

/// Parse a configuration from TOML text (`file` names it in errors): missing settings keep
/// their defaults; unknown keys, wrong types and out-of-range values are errors naming the
/// key and its line.
///
/// # Errors
/// [`ConfigError`] at the offending line.
pub fn parse_config(source: &str, file: Option<&Path>) -> Result<ExperimentConfig, ConfigError> {
    Ok(parse_config_beside(source, file, None)?.0)
}

/// [`parse_config`] of a file that also holds the top-level table `extra` of another
/// reader (`hwirl sweep`'s `[sweep]`, its axes): the configuration, and that table's value
/// when the file has one. Without `extra`, exactly [`parse_config`].
///
/// # Errors
/// [`ConfigError`] at the offending line.
pub fn parse_config_beside(
    source: &str,
    file: Option<&Path>,
    extra: Option<&str>,
) -> Result<(ExperimentConfig, Option<toml::Value>), ConfigError> {
    use serde::Deserialize as _;
    let origin = |line| Origin::File {
        file: file.map(Path::to_path_buf),
        line,
    };
    let toml_error = |e: toml::de::Error| {
        let line = e.span().map(|s| line_of(source, s.start));
        ConfigError {
            origin: origin(line),
            key: line.and_then(|l| key_at_line(source, l)),
            problem: Problem::Toml(Box::new(e)),
        }
    };
    // The parsed document keeps the spans of its keys and values into `source`, so that
    // an error of the rest still names its line once `extra` is taken out.
    let mut table = toml::de::DeTable::parse(source).map_err(toml_error)?;
    let extra = match extra.and_then(|key| table.get_mut().remove(key)) {
        Some(value) => Some(
            toml::Value::deserialize(toml::de::ValueDeserializer::from(value))
                .map_err(toml_error)?,
        ),
        None => None,
    };
    let config =
        ExperimentConfig::deserialize(toml::de::Deserializer::from(table)).map_err(toml_error)?;
    validate(&config).map_err(|(key, problem)| ConfigError {
        origin: origin(line_of_key(source, &key)),
        key: Some(key),
        problem,
    })?;
    Ok((config, extra))
}

/// Read a configuration file ([`parse_config`]); a file that sets no key is refused.
///
/// # Errors
/// [`ConfigError`] naming the file, line and key.
pub fn read_config(path: &Path) -> Result<ExperimentConfig, ConfigError> {
    Ok(read_config_beside(path, None)?.0)
}

/// Read a configuration file that may also hold the table `extra`
/// ([`parse_config_beside`]); a file that sets no key is refused.
///
/// # Errors
/// [`ConfigError`] naming the file, line and key.
pub fn read_config_beside(
    path: &Path,
    extra: Option<&str>,
) -> Result<(ExperimentConfig, Option<toml::Value>), ConfigError> {
    let source = read_to_string(path).map_err(|e| ConfigError {
        origin: Origin::File {
            file: Some(path.to_path_buf()),
            line: None,
        },
        key: None,
        problem: Problem::Read(Box::new(e)),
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
            problem: Problem::NoKey,
        });
    }
    parse_config_beside(&source, Some(path), extra)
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

#[cfg(test)]
mod tests {
    use super::*;
    use hwirl_core::highway::Lane;
    use hwirl_core::start::{StartDistances, StartModel};
    use hwirl_core::style::Style;

    #[test]
    fn the_defaults_round_trip_through_toml() {
        let c = ExperimentConfig::default();
        let text = config_toml(&c).unwrap();
        assert_eq!(parse_config(&text, None).unwrap(), c);
        assert_eq!(parse_config("", None).unwrap(), c);
        assert!(text.contains("gamma = 0.999"), "{text}");
        assert!(text.contains("test_styles = [\"LM3\", \"RM3\"]"), "{text}");
        assert!(
            text.contains("[start]\nlane = 2\ndistances = \"stationary\"\n"),
            "{text}"
        );
        assert!(
            text.contains("[compare]\nlearners = [\"projection\", \"max-margin\", \"maxent\""),
            "{text}"
        );
    }

    #[test]
    fn start_settings_read_from_a_file() {
        let c = parse_config("[start]\nlane = 3\ndistances = [9, 0, 4]\n", None).unwrap();
        let expected = StartModel::in_lane(Lane::Right, StartDistances::Fixed([9, 0, 4]));
        assert_eq!(c.start, expected.unwrap());
        let c = parse_config("[start]\nlane = [0, 0.5, 0.5, 0, 0]\n", None).unwrap();
        assert_eq!(c.start.lanes(), [0.0, 0.5, 0.5, 0.0, 0.0]);
        assert_eq!(c.start.distances(), StartDistances::Stationary);
        assert!(
            config_toml(&c)
                .unwrap()
                .contains("lane = [0.0, 0.5, 0.5, 0.0, 0.0]")
        );
        assert_eq!(parse_config(&config_toml(&c).unwrap(), None).unwrap(), c);
        let c = parse_config("[compare]\nlearners = [\"mwal\", \"projection\"]\n", None).unwrap();
        assert_eq!(c.compare.learners.len(), 2);
        let c = parse_config("[compare]\nlearners = \"bc\"\n", None).unwrap();
        assert_eq!(c.compare.learners.len(), 1);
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
            "output.images=false",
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
            "start.lane=0,0.25,0.5,0.25,0",
            "start.distances=9,9,9",
            "compare.learners=bc,maxent",
        ] {
            c = apply_set(&c, set).unwrap_or_else(|e| panic!("{e}"));
        }
        assert_eq!(c.seed, 7);
        assert_eq!(c.demos_per_style, 3);
        assert_eq!(c.test_styles, [Style::LM3].into_iter().collect());
        assert_eq!(c.learner.name(), "maxent");
        assert_eq!(c.traffic.lanes()[2].arrival, 0.3);
        assert_eq!(c.traffic.lanes()[0].closing, 0.4);
        assert_eq!(c.learn.get::<crate::learn::MwalConfig>().beta, Some(0.5));
        assert!(!c.output.strips);
        assert_eq!(c.start.lanes(), [0.0, 0.25, 0.5, 0.25, 0.0]);
        assert_eq!(c.start.distances(), StartDistances::Fixed([9, 9, 9]));
        let learners: Vec<&str> = c.compare.learners.members().map(|l| l.name()).collect();
        assert_eq!(learners, ["maxent", "bc"]);
        assert_eq!(parse_config(&config_toml(&c).unwrap(), None).unwrap(), c);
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
            "c.toml:1: demo_steps: must be in 1..=1000000, got 0"
        );
        let p = e("[traffic]\np = [0.2, 1.5, 0.3]\n");
        assert!(
            p.contains("arrival probability of lane 2 must be in (0, 1]"),
            "{p}"
        );
        assert!(!e("gamma = 1\n").contains('\n'));
        assert_eq!(
            e("seed = 2\n[start]\nlane = 7\n"),
            "c.toml:3: start.lane: must be a lane 0..=4 or five lane weights summing to 1, got 7"
        );
        assert_eq!(
            e("[start]\nlane = 2\ndistances = [9, 10, 9]\n"),
            "c.toml:3: start.distances: the distance in road lane 2 must be in 0..=9"
        );
        assert_eq!(
            e("[start]\nlane = [0, 0.5, 0.4, 0, 0]\n"),
            "c.toml:2: start.lane: the lane weights must sum to 1, got 0.9"
        );
        let unknown = e("[compare]\nlearners = [\"projection\", \"nope\"]\n");
        assert!(
            unknown.starts_with("c.toml:2: compare.learners: unknown learner `nope` (learners: "),
            "{unknown}"
        );
        assert_eq!(
            e("[compare]\nlearners = []\n"),
            "c.toml:2: compare.learners: must be at least one learner (`hwirl learners` lists \
             them), got none"
        );
        let syntax = e("gamma = = 1\n");
        assert!(
            syntax.starts_with("c.toml:1:") && !syntax.contains('\n'),
            "{syntax}"
        );
    }

    /// Regression (issue 24 §3): `--set` of a 10,000-character dotted key gave an error
    /// line of 10,070 characters; the key and the parser's message are cut.
    #[test]
    fn a_long_dotted_key_is_cut_in_its_error() {
        let key = vec!["k"; 5000].join(".");
        let e = apply_set(&ExperimentConfig::default(), &format!("{key}=1")).unwrap_err();
        let e = e.to_string();
        assert!(e.len() < 600, "{} characters: {e}", e.len());
        assert!(e.contains("(10001 characters)"), "{e}");
        let long = "x".repeat(10_000);
        let e = apply_set(&ExperimentConfig::default(), &format!("{long}=1")).unwrap_err();
        assert!(e.to_string().len() < 600, "{e}");
    }

    /// Regression (issue 24 §3): a `traffic.p` or `traffic.v` of more than three values in
    /// a file was cut to three (15,000 values accepted) while `--set` refused four.
    #[test]
    fn traffic_lists_of_other_than_three_values_are_refused_from_a_file() {
        let many = vec!["0.1"; 15_000].join(", ");
        for text in [
            "[traffic]\np = [0.1, 0.2, 0.3, 0.4]\n".to_owned(),
            format!("[traffic]\nv = [{many}]\n"),
            "[traffic]\np = [0.1, 0.2]\n".to_owned(),
        ] {
            let e = parse_config(&text, Some(Path::new("c.toml"))).unwrap_err();
            let e = e.to_string();
            assert!(e.starts_with("c.toml:2: traffic."), "{e}");
            assert!(
                e.contains("invalid length") && e.contains("3 values, one per road lane"),
                "{e}"
            );
        }
        assert!(apply_set(&ExperimentConfig::default(), "traffic.p=0.1,0.2,0.3,0.4").is_err());
        assert!(parse_config("[traffic]\np = [0.1, 0.2, 0.3]\n", None).is_ok());
    }

    /// Regression (issue 24 §2): `seeds`, `demo_steps`, `demos_per_style` and
    /// `eval_steps` had no upper bound from a file or `--set`; each has one limit, the
    /// same from both, and `demo_steps x demos_per_style` has one too.
    #[test]
    fn every_count_has_one_limit_from_a_file_and_a_set() {
        for (key, max) in [
            ("seeds", 1000u64),
            ("demo_steps", 1_000_000),
            ("demos_per_style", 1000),
            ("eval_steps", 5_000_000),
        ] {
            let over = max + 1;
            let file = parse_config(&format!("{key} = {over}\n"), None).unwrap_err();
            assert_eq!(
                file.to_string(),
                format!("line 1: {key}: must be in 1..={max}, got {over}")
            );
            let set = apply_set(&ExperimentConfig::default(), &format!("{key}={over}"));
            assert_eq!(
                set.unwrap_err().to_string(),
                format!("--set {key}={over}: {key}: must be in 1..={max}, got {over}")
            );
            // (The largest of each, with one-step demonstrations beside it: the product.)
            let largest = match key {
                "demo_steps" => format!("{key} = {max}\n"),
                _ => format!("demo_steps = 1\n{key} = {max}\n"),
            };
            assert!(parse_config(&largest, None).is_ok(), "{largest}");
        }
        let e = parse_config("demo_steps = 1001\ndemos_per_style = 1000\n", None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "line 1: demo_steps: demo_steps x demos_per_style = 1001000 is more than the limit \
             of 1000000 demonstration steps per style"
        );
        assert!(parse_config("demo_steps = 1000\ndemos_per_style = 1000\n", None).is_ok());
    }

    /// A file that cannot be read, or sets no key: typed problems naming the file.
    #[test]
    fn file_problems_are_typed() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("none.toml");
        let e = read_config(&missing).unwrap_err();
        assert!(
            matches!(&e.problem, Problem::Read(input) if input.file == missing),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .starts_with(&format!("{}: ", missing.display()))
        );
        let empty = dir.path().join("empty.toml");
        std::fs::write(&empty, "# nothing\n").unwrap();
        let e = read_config(&empty).unwrap_err();
        assert_eq!(e.problem, Problem::NoKey);
        assert_eq!(
            e.to_string(),
            format!(
                "{}: sets no key (for the defaults, leave out --config)",
                empty.display()
            )
        );
        let e = parse_config("gamma = 1.5\n", None).unwrap_err();
        assert_eq!(
            e.problem,
            Problem::Range {
                rule: "in [0, 1)",
                got: 1.5
            }
        );
        let e = parse_config("[learn.irl]\nepsilonn = 0.1\n", None).unwrap_err();
        assert!(matches!(&e.problem, Problem::Toml(t) if t.message().contains("epsilonn")));
    }

    /// Regression: `config_toml` turned a serialization error into an empty string, so
    /// `config.toml` could be written empty.
    #[test]
    fn a_setting_that_is_not_toml_is_an_error_not_an_empty_file() {
        #[derive(Serialize)]
        struct NotToml {
            list: Vec<Option<u8>>,
        }
        let e = to_toml(&NotToml {
            list: vec![Some(1), None],
        })
        .unwrap_err();
        assert!(std::error::Error::source(&e).is_some(), "{e:?}");
        assert!(
            e.to_string()
                .starts_with("the configuration does not serialize as TOML: "),
            "{e}"
        );
        let text = config_toml(&ExperimentConfig::default()).unwrap();
        assert!(text.contains("gamma = "), "{text}");
    }
}
