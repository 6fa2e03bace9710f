//! Statistics over seeds: one type, [`Stat`], for every mean and standard deviation a
//! report prints.

use serde::Serialize;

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
}
