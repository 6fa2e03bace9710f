//! Statistics over seeds: one type, [`Stat`], for every mean and standard deviation a
//! report prints, and the one-sided tests of "modified beats original" ([`PairedTest`]:
//! an exact sign test and a paired t-test).

use serde::Serialize;
use statrs::distribution::{Binomial, ContinuousCDF, DiscreteCDF, StudentsT};

/// Mean, sample standard deviation (`n - 1`) and count. The standard deviation is absent
/// (`None`, `null` in JSON) for fewer than two values; the mean is NaN (`null` in JSON)
/// for none.
///
/// ```
/// use hwirl::eval::Stat;
/// let s = Stat::of(&[1.0, 2.0, 3.0]);
/// assert_eq!((s.n, s.mean, s.sd), (3, 2.0, Some(1.0)));
/// assert_eq!(Stat::of(&[4.0]).sd, None);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    /// Number of values.
    pub n: usize,
    /// The mean.
    pub mean: f64,
    /// The sample standard deviation (`n - 1`), if `n >= 2`.
    pub sd: Option<f64>,
}

impl Stat {
    /// Of `values`.
    pub fn of(values: &[f64]) -> Stat {
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = (n >= 2).then(|| {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        });
        Stat { n, mean, sd }
    }

    /// `mean ± sd` with `digits` decimals after scaling by `k` (the mean alone without a
    /// standard deviation).
    pub fn display(&self, k: f64, digits: usize) -> String {
        match self.sd {
            Some(sd) => format!("{:.digits$} ± {:.digits$}", k * self.mean, k * sd),
            None => format!("{:.digits$}", k * self.mean),
        }
    }
}

/// A one-sided test of "modified beats original" on paired differences (modified minus
/// original): the exact sign test or the paired t-test.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedTest {
    /// Which test.
    pub test: String,
    /// What was paired.
    pub pairs: String,
    /// Pairs where modified was higher / lower / equal (sign test), or the number of
    /// pairs (t-test, in `better`).
    pub better: usize,
    /// Pairs where modified was lower.
    pub worse: usize,
    /// Ties.
    pub ties: usize,
    /// The t statistic (t-test only).
    pub statistic: Option<f64>,
    /// One-sided p-value for "modified > original".
    pub p_value: f64,
}

/// One-sided exact sign test: P(X >= better) for X ~ Binomial(better + worse, 1/2).
pub(crate) fn sign_test(pairs: &str, diffs: &[f64]) -> PairedTest {
    let better = diffs.iter().filter(|&&d| d > 0.0).count();
    let worse = diffs.iter().filter(|&&d| d < 0.0).count();
    let ties = diffs.len() - better - worse;
    let n = (better + worse) as u64;
    let p_value = if n == 0 || better == 0 {
        1.0
    } else {
        Binomial::new(0.5, n).map_or(f64::NAN, |b| b.sf(better as u64 - 1))
    };
    PairedTest {
        test: "exact one-sided sign test".into(),
        pairs: pairs.into(),
        better,
        worse,
        ties,
        statistic: None,
        p_value,
    }
}

/// One-sided paired t-test of mean(diffs) > 0 (needs two or more pairs).
pub(crate) fn paired_t(pairs: &str, diffs: &[f64]) -> Option<PairedTest> {
    if diffs.len() < 2 {
        return None;
    }
    let stat = Stat::of(diffs);
    let (mean, sd) = (stat.mean, stat.sd.unwrap_or(0.0));
    let n = diffs.len() as f64;
    let t = mean / (sd / n.sqrt());
    let p_value = if sd == 0.0 {
        if mean > 0.0 { 0.0 } else { 1.0 }
    } else {
        StudentsT::new(0.0, 1.0, n - 1.0).map_or(f64::NAN, |d| d.sf(t))
    };
    Some(PairedTest {
        test: "one-sided paired t-test".into(),
        pairs: pairs.into(),
        better: diffs.len(),
        worse: 0,
        ties: 0,
        statistic: Some(t),
        p_value,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_value_has_no_sd_and_none_has_no_mean() {
        assert_eq!(Stat::of(&[2.5]).sd, None);
        assert!(Stat::of(&[]).mean.is_nan());
        let s = Stat::of(&[1.0, 3.0]);
        assert_eq!(s.sd, Some(2f64.sqrt()));
        assert_eq!(s.display(100.0, 1), "200.0 ± 141.4");
        assert_eq!(Stat::of(&[0.5]).display(100.0, 1), "50.0");
    }

    #[test]
    fn sign_test_matches_the_binomial_tail() {
        // 9 better, 1 worse: P(X >= 9 | n = 10) = 11 / 1024.
        let mut d = vec![0.1; 9];
        d.push(-0.1);
        d.push(0.0);
        let t = sign_test("x", &d);
        assert_eq!((t.better, t.worse, t.ties), (9, 1, 1));
        assert!((t.p_value - 11.0 / 1024.0).abs() < 1e-12, "{}", t.p_value);
        assert_eq!(sign_test("x", &[-1.0]).p_value, 1.0);
    }

    #[test]
    fn paired_t_matches_a_hand_computation() {
        // diffs 1, 2, 3: mean 2, sd 1, t = 2 / (1 / sqrt 3) = 3.464, df 2: p = 0.0371.
        let t = paired_t("x", &[1.0, 2.0, 3.0]).unwrap();
        assert!((t.statistic.unwrap() - 12f64.sqrt()).abs() < 1e-12);
        assert!((t.p_value - 0.037_086).abs() < 1e-5, "{}", t.p_value);
        assert!(paired_t("x", &[1.0]).is_none());
    }
}
