//! `--set KEY=VALUE` (and a sweep's `--vary KEY=V1,V2,...`): values written on the command
//! line, and a configuration with one dotted key changed, checked as a file would be.

use super::{ConfigError, Origin, Problem, validate};
use crate::experiment::ExperimentConfig;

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

/// A command-line override that is not `KEY=VALUE`: the argument as given.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("expected KEY=VALUE, got {0:?}")]
pub struct NotKeyValue(pub String);

/// Split `KEY=VALUE` at its first `=`.
///
/// # Errors
/// [`NotKeyValue`] when there is no `=` or no key.
pub fn split_set(set: &str) -> Result<(&str, &str), NotKeyValue> {
    match set.split_once('=') {
        Some((key, value)) if !key.trim().is_empty() => Ok((key.trim(), value)),
        _ => Err(NotKeyValue(set.to_owned())),
    }
}

/// `config` with dotted `key` set to `value`, checked as a file would be; `origin` is the
/// command-line option it came from, for errors ([`Origin::Option`]: `--set gamma=0.9`).
///
/// # Errors
/// [`ConfigError`] naming the option and the key.
pub fn set_value(
    config: &ExperimentConfig,
    key: &str,
    value: toml::Value,
    origin: &Origin,
) -> Result<ExperimentConfig, ConfigError> {
    let err = |key: &str, problem: Problem| ConfigError {
        origin: origin.clone(),
        key: Some(key.to_owned()),
        problem,
    };
    let mut table = toml::Table::try_from(config).map_err(|e| err(key, Problem::Table(e)))?;
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    let (last, path) = parts
        .split_last()
        .ok_or_else(|| err(key, Problem::EmptyKey))?;
    let mut at = &mut table;
    for (i, part) in path.iter().enumerate() {
        let entry = at
            .entry((*part).to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        at = entry
            .as_table_mut()
            .ok_or_else(|| err(key, Problem::NotATable(parts[..=i].join("."))))?;
    }
    at.insert((*last).to_owned(), value);
    let config: ExperimentConfig = table
        .try_into()
        .map_err(|e: toml::de::Error| err(key, Problem::Toml(Box::new(e))))?;
    validate(&config).map_err(|(k, problem)| err(&k, problem))?;
    Ok(config)
}

/// `config` with one `KEY=VALUE` override applied ([`set_value`] of [`parse_value`]).
///
/// # Errors
/// [`ConfigError`] naming the override and the key.
pub fn apply_set(config: &ExperimentConfig, set: &str) -> Result<ExperimentConfig, ConfigError> {
    let origin = Origin::Option {
        option: "--set",
        argument: set.to_owned(),
    };
    let (key, value) = split_set(set).map_err(|e| ConfigError {
        origin: origin.clone(),
        key: None,
        problem: e.into(),
    })?;
    set_value(config, key, parse_value(value), &origin)
}

#[cfg(test)]
mod tests {
    use super::*;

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

    /// The problems are typed: each variant holds its values, and its message is the one
    /// the command line prints.
    #[test]
    fn set_errors_are_typed() {
        let split = split_set("gamma").unwrap_err();
        assert_eq!(split, NotKeyValue("gamma".into()));
        assert_eq!(split.to_string(), "expected KEY=VALUE, got \"gamma\"");
        assert!(matches!(split_set(" =1"), Err(NotKeyValue(s)) if s == " =1"));
        assert_eq!(split_set("a.b = 1"), Ok(("a.b", " 1")));
        let c = ExperimentConfig::default();
        let all_but_one = "LN,MN,RN,LA,MA,RA,LOA,ROA,LM1,LM2,LM3,MM1,MM2,RM1,RM2,RM3,LOB,MB";
        let cases = [
            (
                "gamma".to_owned(),
                None,
                Problem::NotKeyValue(split),
                "--set gamma: expected KEY=VALUE, got \"gamma\"".to_owned(),
            ),
            (
                "gamma=1.5".to_owned(),
                Some("gamma"),
                Problem::Range {
                    rule: "in [0, 1)",
                    got: 1.5,
                },
                "--set gamma=1.5: gamma: must be in [0, 1), got 1.5".to_owned(),
            ),
            (
                "demo_steps=0".to_owned(),
                Some("demo_steps"),
                Problem::Bounds {
                    min: 1,
                    max: 1_000_000,
                    got: 0,
                },
                "--set demo_steps=0: demo_steps: must be in 1..=1000000, got 0".to_owned(),
            ),
            (
                format!("test_styles={all_but_one}"),
                Some("test_styles"),
                Problem::Count {
                    rule: "at most 17 styles (the PCA needs two)",
                    got: 18,
                },
                format!(
                    "--set test_styles={all_but_one}: test_styles: must be at most 17 styles \
                     (the PCA needs two), got 18"
                ),
            ),
            (
                "gamma.x=1".to_owned(),
                Some("gamma.x"),
                Problem::NotATable("gamma".into()),
                "--set gamma.x=1: gamma.x: gamma is a setting, not a table".to_owned(),
            ),
            (
                "compare.learners=".to_owned(),
                Some("compare.learners"),
                Problem::NoLearner,
                "--set compare.learners=: compare.learners: must be at least one learner \
                 (`hwirl learners` lists them), got none"
                    .to_owned(),
            ),
        ];
        for (set, key, problem, message) in cases {
            let err = apply_set(&c, &set).unwrap_err();
            let origin = Origin::Option {
                option: "--set",
                argument: set.clone(),
            };
            assert_eq!(err.origin, origin, "{set}");
            assert_eq!(err.key.as_deref(), key, "{set}");
            assert_eq!(err.problem, problem, "{set}");
            assert_eq!(err.to_string(), message, "{set}");
        }
        let err = apply_set(&c, "gama=0.9").unwrap_err();
        assert!(matches!(err.problem, Problem::Toml(_)), "{err:?}");
        assert!(
            std::error::Error::source(&err).is_some(),
            "the problem is the source"
        );
    }

    #[test]
    fn start_and_compare_overrides_are_checked() {
        let c = ExperimentConfig::default();
        let e = |s: &str| apply_set(&c, s).unwrap_err().to_string();
        assert_eq!(
            e("start.lane=5"),
            "--set start.lane=5: start.lane: must be a lane 0..=4 or five lane weights \
             summing to 1, got 5"
        );
        assert_eq!(
            e("start.lane=0,0.5,0.4,0,0"),
            "--set start.lane=0,0.5,0.4,0,0: start.lane: the lane weights must sum to 1, got 0.9"
        );
        assert!(e("start.lane=0.5,0.5").contains("start.lane: must be five lane weights"));
        assert!(e("start.lane=-1,1,1,0,0").contains("the weight of lane 0 must be finite"));
        assert_eq!(
            e("start.distances=9,10,9"),
            "--set start.distances=9,10,9: start.distances: the distance in road lane 2 must \
             be in 0..=9"
        );
        assert!(e("start.distances=9,-1,9").contains("road lane 2 must be in 0..=9"));
        assert!(e("start.distances=uniform").contains("must be \"stationary\" or three"));
        assert!(e("start.distances=9,9").contains("got 2 values"));
        assert!(e("start.lanes=1").contains("start.lanes: unknown field `lanes`"));
        assert!(e("compare.learners=projection,nope").starts_with(
            "--set compare.learners=projection,nope: compare.learners: unknown learner `nope`"
        ));
        assert_eq!(
            e("compare.learners="),
            "--set compare.learners=: compare.learners: must be at least one learner \
             (`hwirl learners` lists them), got none"
        );
        for bad in [
            "start.lane=5",
            "start.distances=9,10,9",
            "compare.learners=x",
        ] {
            assert!(!e(bad).contains('\n'), "{bad}");
        }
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

    #[test]
    fn the_plain_networks_settings_are_what_their_documented_flags_set() {
        let mut config = ExperimentConfig::default();
        for set in [
            "learn.deep_maxent.skip=false",
            "learn.deep_maxent.l2=0.0001",
            "learn.deep_maxent.l2_per_demonstration=false",
            "learn.deep_maxent.linear_l2=0",
            "learn.deep_maxent.maxent_start=false",
            "learn.deep_maxent.empirical_start=false",
        ] {
            config = apply_set(&config, set).unwrap();
        }
        assert_eq!(
            config.learn.get::<crate::learn::DeepMaxEntConfig>(),
            crate::learn::DeepMaxEntConfig::plain()
        );
        assert_ne!(
            crate::learn::DeepMaxEntConfig::plain(),
            crate::learn::DeepMaxEntConfig::default()
        );
    }
}
