//! The report of `hwirl reproduce` written out: the paper's Table 2 beside hwirl's as
//! text and `table2.csv` (the report itself, [`Report`], is computed by
//! [`crate::experiment::table2`]; the paper's Fig. 2 and 3 are drawn by
//! `crate::report::figures`).

use std::fmt::Write as _;

use hwirl_core::highway::STATES;

use crate::eval::stats::Stat;
use crate::experiment::table2::Report;

/// A fraction as a percentage with two decimals.
pub(crate) fn pct(x: f64) -> String {
    format!("{:.2}%", 100.0 * x)
}

fn pct_sd(s: Stat) -> String {
    match s.sd {
        Some(sd) => format!("{:.1}±{:.1}%", 100.0 * s.mean, 100.0 * sd),
        None => format!("{:.1}%", 100.0 * s.mean),
    }
}

/// A standard deviation for a CSV cell: empty where there is none.
fn csv_sd(s: Stat) -> String {
    s.sd.map_or_else(String::new, |sd| format!("{sd:.6}"))
}

/// The paper's Table 2 beside hwirl's, as printed by `hwirl reproduce`.
pub fn table_text(report: &Report) -> String {
    let k = report.seeds.len();
    let mut out = String::new();
    let c = &report.config;
    let _ = writeln!(
        out,
        "hwirl reproduce: {} method, seed{} {}, gamma {}, {} demonstration steps per style",
        c.learner.name(),
        if k > 1 { "s" } else { "" },
        if k > 1 {
            format!("{}..={}", report.seeds[0], report.seeds[k - 1])
        } else {
            report.seeds[0].to_string()
        },
        c.gamma,
        c.demo_steps
    );
    let ev: Vec<String> = report
        .eigenvalues
        .iter()
        .map(|e| format!("{e:.3e}"))
        .collect();
    let _ = writeln!(
        out,
        "abstract features d = {} (paper: {}; {:.1}% of the eigenvalue sum); eigenvalues: {}",
        report.d,
        report.paper_d,
        100.0 * c.pca.variance_share,
        ev.join(" ")
    );
    let _ = writeln!(
        out,
        "\nsimilarity = share of all {STATES} states where the learned policy acts as the style (the paper's measure);\n\
         visited   = the same, weighted by the style's own state-visit frequency.\n\
         The paper gives only the means of its Table 2 here; per-style paper figures are not available to hwirl (shown as -).\n"
    );
    let _ = writeln!(
        out,
        "{:<5} | {:>10} {:>10} | {:>11} {:>11} | {:>11} {:>11} | {:>8} {:>8} {:>8}",
        "style",
        "paper orig",
        "paper mod",
        "hwirl orig",
        "hwirl mod",
        "visit orig",
        "visit mod",
        "coll sty",
        "coll org",
        "coll mod"
    );
    let _ = writeln!(out, "{}", "-".repeat(112));
    for s in &report.styles {
        let name = if s.test_style {
            format!("{}*", s.style)
        } else {
            s.style.clone()
        };
        let _ = writeln!(
            out,
            "{:<5} | {:>10} {:>10} | {:>11} {:>11} | {:>11} {:>11} | {:>8} {:>8} {:>8}",
            name,
            "-",
            "-",
            pct_sd(s.original.similarity_all),
            pct_sd(s.modified.similarity_all),
            pct_sd(s.original.similarity_visited),
            pct_sd(s.modified.similarity_visited),
            pct(s.style_drive.collision_rate()),
            pct(s.original.drive.collision_rate()),
            pct(s.modified.drive.collision_rate()),
        );
    }
    let _ = writeln!(out, "{}", "-".repeat(112));
    let m = &report.mean;
    let _ = writeln!(
        out,
        "{:<5} | {:>10} {:>10} | {:>11} {:>11} | {:>11} {:>11} |",
        "mean",
        pct(report.paper_mean.original),
        pct(report.paper_mean.modified),
        pct_sd(m.original.similarity_all),
        pct_sd(m.modified.similarity_all),
        pct_sd(m.original.similarity_visited),
        pct_sd(m.modified.similarity_visited),
    );
    let _ = writeln!(
        out,
        "\n* held out of the PCA basis (test styles). coll = collisions per step over a {}-step drive: the style's own, then the learned policies'.",
        c.eval_steps
    );
    let _ = writeln!(out, "{}", convergence_line(report));
    if !c.learner.get().linear_reward() {
        let _ = writeln!(
            out,
            "images: none: {} learns no linear reward (its policies are in policies/; `hwirl export --policy` packs one)",
            c.learner.name()
        );
    }
    if let Some(worst) = report
        .images
        .iter()
        .min_by(|a, b| a.policy_agreement.total_cmp(&b.policy_agreement))
    {
        let _ = writeln!(
            out,
            "images: {} signed (policy, projection, reward) in images/; value iteration on the dequantized int16 reward keeps the float policy's action on >= {:.2}% of states (worst: {} {})",
            report.images.len(),
            100.0 * worst.policy_agreement,
            worst.style,
            worst.variant
        );
    }
    for t in &report.tests {
        let detail = match t.statistic {
            Some(stat) => format!("t = {stat:.2}, {} pairs", t.better),
            None => format!("{} better, {} worse, {} tied", t.better, t.worse, t.ties),
        };
        let _ = writeln!(
            out,
            "modified > original, {} over {}: {detail}, p = {:.3e}",
            t.test, t.pairs, t.p_value
        );
    }
    out
}

/// Whether every learning run reached its tolerance, or which stopped at the cap.
fn convergence_line(report: &Report) -> String {
    let mut runs = 0;
    let mut capped = Vec::new();
    for s in &report.styles {
        for (variant, v) in [("original", &s.original), ("modified", &s.modified)] {
            for (&seed, &converged) in report.seeds.iter().zip(&v.converged) {
                runs += 1;
                if !converged {
                    capped.push(format!("{} {variant} seed {seed}", s.style));
                }
            }
        }
    }
    let learner = report.config.learner.name();
    match super::not_converged(learner, capped.len(), runs) {
        None => format!("{learner}: all {runs} learning runs converged"),
        Some(line) if capped.len() == runs => line,
        Some(line) => format!("{line}: {}", capped.join(", ")),
    }
}

/// `table2.csv`: one row per style and the mean row.
pub fn table_csv(report: &Report) -> String {
    let mut out = String::from(
        "style,test_style,paper_original,paper_modified,original_all,modified_all,original_all_sd,modified_all_sd,\
         original_visited,modified_visited,original_visited_sd,modified_visited_sd,\
         style_collision_rate,original_collision_rate,modified_collision_rate\n",
    );
    for s in &report.styles {
        let _ = writeln!(
            out,
            "{},{},,,{:.6},{:.6},{},{},{:.6},{:.6},{},{},{:.6},{:.6},{:.6}",
            s.style,
            s.test_style,
            s.original.similarity_all.mean,
            s.modified.similarity_all.mean,
            csv_sd(s.original.similarity_all),
            csv_sd(s.modified.similarity_all),
            s.original.similarity_visited.mean,
            s.modified.similarity_visited.mean,
            csv_sd(s.original.similarity_visited),
            csv_sd(s.modified.similarity_visited),
            s.style_drive.collision_rate(),
            s.original.drive.collision_rate(),
            s.modified.drive.collision_rate()
        );
    }
    let m = &report.mean;
    let _ = writeln!(
        out,
        "mean,,{:.4},{:.4},{:.6},{:.6},{},{},{:.6},{:.6},{},{},,,",
        report.paper_mean.original,
        report.paper_mean.modified,
        m.original.similarity_all.mean,
        m.modified.similarity_all.mean,
        csv_sd(m.original.similarity_all),
        csv_sd(m.modified.similarity_all),
        m.original.similarity_visited.mean,
        m.modified.similarity_visited.mean,
        csv_sd(m.original.similarity_visited),
        csv_sd(m.modified.similarity_visited)
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::ExperimentConfig;
    use crate::experiment::table2::summarize;

    /// Two seeds of 19 styles, figures chosen so every aggregate is a short fraction.
    /// Seed 1: original 0.60 everywhere; modified 0.70 on the first 17 styles, 0.50 on MB
    /// (worse) and 0.60 on ROB (a tie). Seed 2: original 0.80, modified 0.90 everywhere.
    /// Visited: original 0.90; modified 0.80 (seed 1) and 0.85 (seed 2), worse throughout.
    #[test]
    fn summarize_matches_a_hand_computed_example() {
        let [one, two] = crate::experiment::paired::tests::two_seeds();
        let config = ExperimentConfig::default();
        let report = summarize(&config, &[one, two], vec![3.0, 4.0]);
        let close = |got: f64, want: f64| {
            assert!((got - want).abs() < 1e-12, "{got} != {want}");
        };

        assert_eq!(report.seeds, [1, 2]);
        assert_eq!((report.d, report.d_per_seed.clone()), (2, vec![2, 2]));
        assert_eq!(report.seconds_per_seed, [3.0, 4.0]);
        assert_eq!(report.styles.len(), 19);
        // The held-out styles are the configuration's: LM3 (10) and RM3 (15).
        let held_out: Vec<&str> = report
            .styles
            .iter()
            .filter(|s| s.test_style)
            .map(|s| s.style.as_str())
            .collect();
        assert_eq!(held_out, ["LM3", "RM3"]);

        // Per style, over the two seeds: MB's modified is (0.50 + 0.90) / 2.
        let mb = &report.styles[17];
        assert_eq!(mb.style, "MB");
        close(mb.original.similarity_all.mean, 0.70);
        close(mb.modified.similarity_all.mean, 0.70);
        close(mb.modified.similarity_all.sd.unwrap(), 0.08f64.sqrt());
        assert_eq!(mb.original.iterations, [40, 40]);
        assert_eq!(mb.modified.converged, [true, true]);
        assert_eq!(mb.original.best_iteration, [20, 20]);

        // Means over the 19 styles, then over seeds. Original: seeds 0.60 and 0.80.
        let m = &report.mean;
        close(m.original.similarity_all.mean, 0.70);
        close(m.original.similarity_all.sd.unwrap(), 0.02f64.sqrt());
        // Modified: seed 1 (17 x 0.70 + 0.50 + 0.60) / 19 = 13 / 19, seed 2 0.90.
        close(m.modified.similarity_all.mean, (13.0 / 19.0 + 0.90) / 2.0);
        close(m.original.similarity_visited.mean, 0.90);
        close(m.modified.similarity_visited.mean, 0.825);

        // The sign test over the 38 (style, seed) pairs: 17 + 19 better, 1 worse, 1 tie;
        // P(X >= 36 | n = 37) = (37 + 1) / 2^37.
        let t = &report.tests;
        assert_eq!(t.len(), 4);
        assert_eq!((t[0].better, t[0].worse, t[0].ties), (36, 1, 1));
        close(t[0].p_value, 38.0 / 2f64.powi(37));
        // Visited: worse on all 38.
        assert_eq!((t[1].better, t[1].worse, t[1].ties), (0, 38, 0));
        assert_eq!(t[1].p_value, 1.0);
        // The paired t-test over per-seed means: differences 8/95 and 9.5/95, mean
        // 8.75/95, sd 1.5/(95 sqrt 2): t = 8.75 x 2 / 1.5 = 35/3 with 1 degree of freedom,
        // p = 1/2 - atan(35/3)/pi.
        assert_eq!(t[2].better, 2);
        close(t[2].statistic.unwrap(), 35.0 / 3.0);
        close(
            t[2].p_value,
            0.5 - (35.0f64 / 3.0).atan() / std::f64::consts::PI,
        );
        // Visited: differences -0.10 and -0.05, so t < 0 and p > 1/2.
        assert!(t[3].statistic.unwrap() < 0.0 && t[3].p_value > 0.5);

        // The text says how many of the 76 runs stopped at the cap, and which.
        let text = table_text(&report);
        assert!(
            text.contains("projection: NOT CONVERGED in 38 of 76 learning runs"),
            "{text}"
        );
        assert!(text.contains("LN original seed 1, LN original seed 2, MN original seed 1"));
        assert!(text.contains("36 better, 1 worse, 1 tied"), "{text}");
        let csv = table_csv(&report);
        assert!(csv.contains("\nMB,false,,,0.700000,0.700000,"), "{csv}");
    }
}
