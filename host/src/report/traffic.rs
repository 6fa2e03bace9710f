//! `hwirl fit-traffic`'s files ([`crate::vehicle_log::fit::TrafficFit`]): the configuration
//! file that `--config` takes, the goodness-of-fit table and its figure, and the text.

use std::io;
use std::path::Path;

use hwirl_core::highway::{GRIDS, RoadLane, TrafficModel};

use crate::io::files::write_atomically;
use crate::vehicle_log::fit::{Estimate, FitError, TrafficFit, Transition};

/// Where a fit came from, for the comments of its files.
#[derive(Debug, Clone, PartialEq)]
pub struct FitSource<'a> {
    /// The log's path, as given.
    pub log: &'a Path,
    /// Its data rows.
    pub rows: usize,
    /// The quantizer's cell length, metres.
    pub cell_m: f32,
    /// The quantizer's range, metres.
    pub range_m: f32,
}

/// One estimate as `0.2031 +- 0.0040 (203 of 1000)`.
fn estimate_text(e: &Estimate) -> String {
    format!(
        "{:.4} +- {:.4} ({} of {})",
        e.value, e.se, e.events, e.trials
    )
}

/// The text `fit-traffic` prints: per lane the estimates and the share left out.
pub fn fit_text(fit: &TrafficFit) -> String {
    let mut text = String::new();
    for (k, lane) in RoadLane::ALL.iter().zip(&fit.lanes) {
        text.push_str(&format!(
            "lane {}: p = {}, v = {}; {:.1}% of its {} transitions the model cannot express\n",
            k.lane().index(),
            estimate_text(&lane.arrival),
            estimate_text(&lane.closing),
            100.0 * lane.inexpressible as f64 / lane.transitions as f64,
            lane.transitions
        ));
    }
    text.push_str(&format!(
        "all lanes: {:.1}% of the transitions the model cannot express (left out of the likelihood)\n",
        100.0 * fit.inexpressible_share()
    ));
    text
}

/// The configuration file of a fit: `[traffic] p = [...] v = [...]`, with the standard
/// errors and counts as comments. It parses back as a configuration whose traffic is the
/// fit's model (checked here).
///
/// # Errors
/// The fit is not a valid traffic model ([`TrafficFit::model`]).
pub fn traffic_toml(fit: &TrafficFit, source: &FitSource<'_>) -> Result<String, FitError> {
    let model = fit.model()?;
    let mut text = format!(
        "# hwirl's traffic model fitted by `hwirl fit-traffic` from {} ({} rows; cells of {} m, range {} m).\n\
         # Maximum likelihood of the transitions the model can express (the others left out);\n\
         # standard errors sqrt(p (1 - p) / trials). `--config` of this file drives with it.\n",
        source.log.display(),
        source.rows,
        source.cell_m,
        source.range_m
    );
    for line in fit_text(fit).lines() {
        text.push_str(&format!("# {line}\n"));
    }
    let list = |f: &dyn Fn(usize) -> f64| {
        (0..3)
            .map(|k| format!("{:?}", f(k)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let lanes = model.lanes();
    text.push_str(&format!(
        "[traffic]\np = [{}]\nv = [{}]\n",
        list(&|k| lanes[k].arrival),
        list(&|k| lanes[k].closing)
    ));
    Ok(text)
}

/// The goodness-of-fit table: per lane and observed transition `from -> to` (every one
/// observed or predicted), its kind, count, observed share of the transitions from `from`
/// and the fitted model's probability.
pub fn fit_csv(fit: &TrafficFit) -> String {
    let mut csv = String::from("lane,from,to,kind,count,observed,predicted\n");
    for k in RoadLane::ALL {
        for from in 0..GRIDS as u8 {
            let total = fit.counts.from_total(k, from);
            for to in 0..GRIDS as u8 {
                let count = fit.counts.counts[k.position()][usize::from(from)][usize::from(to)];
                let predicted = fit.predicted(k, from, to);
                if count == 0 && predicted == 0.0 {
                    continue;
                }
                let observed = if total == 0 {
                    String::new()
                } else {
                    format!("{:?}", count as f64 / total as f64)
                };
                csv.push_str(&format!(
                    "{},{from},{to},{},{count},{observed},{predicted:?}\n",
                    k.lane().index(),
                    kind_name(Transition::of(from, to))
                ));
            }
        }
    }
    csv
}

/// A transition kind's name in the table.
fn kind_name(t: Transition) -> &'static str {
    match t {
        Transition::Arrival => "arrival",
        Transition::NoArrival => "no_arrival",
        Transition::Closing => "closing",
        Transition::NoClosing => "no_closing",
        Transition::Inexpressible => "inexpressible",
    }
}

/// The goodness-of-fit figure: per lane and distance, the observed share of the model's
/// event (an arrival from 0 and 9, a closing from 1..=8, with its binomial standard error)
/// beside the fitted probability, and the share of transitions the model cannot express.
#[cfg(feature = "plots")]
pub fn fit_svg(fit: &TrafficFit) -> Result<String, crate::report::DrawError> {
    use crate::report::chart::{BarChart, Series};
    use plotters::style::RGBColor;
    let mut categories = Vec::new();
    let (mut observed, mut errors, mut predicted, mut other) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for k in RoadLane::ALL {
        for from in 0..GRIDS as u8 {
            let total = fit.counts.from_total(k, from);
            let row = &fit.counts.counts[k.position()][usize::from(from)];
            let (mut events, mut bad) = (0, 0);
            for (to, &c) in (0u8..).zip(row) {
                match Transition::of(from, to) {
                    Transition::Arrival | Transition::Closing => events += c,
                    Transition::Inexpressible => bad += c,
                    _ => {}
                }
            }
            let e = Estimate::of(events, total);
            let event_to = if matches!(from, 1..=8) { from - 1 } else { 8 };
            categories.push(format!("{}:{from}", k.lane().index()));
            observed.push(if total == 0 { 0.0 } else { e.value });
            errors.push(if total == 0 { 0.0 } else { e.se });
            predicted.push(fit.predicted(k, from, event_to));
            other.push(if total == 0 {
                0.0
            } else {
                bad as f64 / total as f64
            });
        }
    }
    BarChart {
        title: "Goodness of fit: observed against fitted transitions per road lane and distance"
            .into(),
        y_label: "share of the transitions from the distance".into(),
        x_label: "road lane:distance (event: arrival at 8 from 0 and 9, closing one cell from 1-8)"
            .into(),
        categories,
        lines: Vec::new(),
        series: vec![
            Series {
                name: "observed event share (+- 1 SE)".into(),
                colour: RGBColor(40, 120, 200),
                values: observed,
                errors: Some(errors),
            },
            Series {
                name: "fitted model (p_k from 0 and 9, v_k from 1-8)".into(),
                colour: RGBColor(150, 150, 150),
                values: predicted,
                errors: None,
            },
            Series {
                name: "observed share the model cannot express".into(),
                colour: RGBColor(200, 90, 40),
                values: other,
                errors: None,
            },
        ],
        references: Vec::new(),
        share: None,
        cut: None,
        marked: None,
        y_range: (0.0, 1.0),
        percent: true,
    }
    .to_svg()
}

/// Write a fit: `toml` (the configuration file), and beside it `STEM-fit.csv` and (with
/// `plots`) `STEM-fit.svg`, where `STEM` is `toml`'s file name without its extension.
/// Each is written atomically.
///
/// # Errors
/// The fit is not a valid traffic model (nothing is written), or a file cannot be written.
pub fn write_fit(
    fit: &TrafficFit,
    source: &FitSource<'_>,
    toml: &Path,
) -> io::Result<TrafficModel> {
    let model = fit.model().map_err(io::Error::other)?;
    let text = traffic_toml(fit, source).map_err(io::Error::other)?;
    let parsed = crate::config::parse_config(&text, Some(toml)).map_err(io::Error::other)?;
    if parsed.traffic != model {
        return Err(io::Error::other(
            "the written traffic model does not read back as fitted",
        ));
    }
    let stem = toml
        .file_stem()
        .map_or_else(|| "traffic".into(), |s| s.to_string_lossy().into_owned());
    let dir = toml.parent().unwrap_or(Path::new(""));
    write_atomically(&dir.join(format!("{stem}-fit.csv")), |w| {
        w.write_all(fit_csv(fit).as_bytes())
    })?;
    #[cfg(feature = "plots")]
    {
        let svg = fit_svg(fit).map_err(io::Error::other)?;
        write_atomically(&dir.join(format!("{stem}-fit.svg")), |w| {
            w.write_all(svg.as_bytes())
        })?;
    }
    write_atomically(toml, |w| w.write_all(text.as_bytes()))?;
    Ok(model)
}
