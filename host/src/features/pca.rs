//! Abstract features by principal component analysis of demonstration zetas (the
//! paper's Section 3).
//!
//! Given `tau` demonstration feature expectations `zeta_1..zeta_tau` (vectors of `n`
//! state-action frequencies), centre them on their mean and find the principal
//! components. With `tau` (17) samples in `n` (25000) dimensions, the eigenvectors come
//! from the `tau x tau` Gram matrix `G = X X^T` of the centred samples `X`: if
//! `G u = lambda u`, then `e = X^T u / sqrt(lambda)` is a unit eigenvector of the sample
//! covariance `X^T X / (tau - 1)` with eigenvalue `ev = lambda / (tau - 1)`. The leading
//! `d` components whose eigenvalues make up a given share of the eigenvalue sum (99.9% by
//! default) are kept; the abstract feature vector of a pair is `phi(s,a) = [e_1..e_d]^T
//! Phi(s,a)` (component `(s,a)` of each `e_i`), and a policy's abstract feature
//! expectation is `mu = E^T (zeta - mean)`.
//!
//! ```
//! use hwirl::features::PcaConfig;
//!
//! let samples = vec![vec![1.0, 0.0, 0.0], vec![0.0, 1.0, 0.0], vec![0.0, 0.0, 1.0]];
//! let pca = PcaConfig::default().fit(&samples).unwrap();
//! assert_eq!(pca.d(), 2); // three centred points span a plane
//! assert!((pca.eigenvalues()[0] - pca.eigenvalues()[1]).abs() < 1e-12);
//! ```

use nalgebra::{DMatrix, SymmetricEigen};

/// Parameters of the PCA: which share of the eigenvalue sum the kept components make up.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct PcaConfig {
    /// Keep the fewest leading components whose eigenvalues reach this share of the sum
    /// of all eigenvalues, in `(0, 1]`. The paper uses 99.9%.
    pub variance_share: f64,
}

impl Default for PcaConfig {
    fn default() -> Self {
        PcaConfig {
            variance_share: 0.999,
        }
    }
}

/// Why a PCA could not be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PcaError {
    /// A basis episode of [`crate::features::FeatureMap::from_basis`] visits a pair outside the MDP.
    #[error("basis episode {index}: {error}")]
    Episode {
        /// The episode, 0-based.
        index: usize,
        /// The pair and the MDP's size.
        error: crate::solve::SolveError,
    },
    /// Fewer than two samples.
    #[error("PCA needs at least 2 samples, got {0}")]
    TooFewSamples(usize),
    /// Samples of different lengths.
    #[error("sample {index} has {found} entries, expected {expected}")]
    Ragged {
        /// The sample.
        index: usize,
        /// Its length.
        found: usize,
        /// The first sample's length.
        expected: usize,
    },
    /// A sample holds NaN or infinity.
    #[error("sample {0} holds a value that is not finite")]
    NotFinite(usize),
    /// The share is not in (0, 1].
    #[error("variance share must be in (0, 1], got {0}")]
    Share(f64),
    /// All samples are equal: there is no variance to explain.
    #[error("all samples are identical: no principal components")]
    NoVariance,
}

/// A fitted PCA: the mean, all eigenvalues and the kept eigenvectors.
#[derive(Debug, Clone, PartialEq)]
pub struct Pca {
    mean: Vec<f64>,
    eigenvalues: Vec<f64>,
    /// The kept eigenvectors, `d` rows of `n`.
    components: Vec<Vec<f64>>,
}

/// Eigenvalues of the Gram matrix below this fraction of the largest are numerically zero.
const RANK_TOLERANCE: f64 = 1e-12;

impl PcaConfig {
    /// Fit the PCA to `samples` (each a vector of the same length).
    pub fn fit(&self, samples: &[Vec<f64>]) -> Result<Pca, PcaError> {
        if !(self.variance_share > 0.0 && self.variance_share <= 1.0) {
            return Err(PcaError::Share(self.variance_share));
        }
        let tau = samples.len();
        if tau < 2 {
            return Err(PcaError::TooFewSamples(tau));
        }
        let n = samples[0].len();
        for (index, s) in samples.iter().enumerate() {
            if s.len() != n {
                return Err(PcaError::Ragged {
                    index,
                    found: s.len(),
                    expected: n,
                });
            }
            if s.iter().any(|x| !x.is_finite()) {
                return Err(PcaError::NotFinite(index));
            }
        }
        let mut mean = vec![0.0; n];
        for s in samples {
            mean.iter_mut().zip(s).for_each(|(m, x)| *m += x);
        }
        mean.iter_mut().for_each(|m| *m /= tau as f64);
        // X: tau x n, the centred samples.
        let x = DMatrix::from_fn(tau, n, |i, j| samples[i][j] - mean[j]);
        let gram = &x * x.transpose();
        let eigen = SymmetricEigen::new(gram);
        // nalgebra returns the eigenvalues unsorted: order them, largest first.
        let mut order: Vec<usize> = (0..tau).collect();
        order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
        let top = eigen.eigenvalues[order[0]];
        if top.is_nan() || top <= 0.0 {
            return Err(PcaError::NoVariance);
        }
        let denom = (tau - 1) as f64;
        let eigenvalues: Vec<f64> = order
            .iter()
            .map(|&i| {
                let l = eigen.eigenvalues[i];
                if l > RANK_TOLERANCE * top {
                    l / denom
                } else {
                    0.0
                }
            })
            .collect();
        let total: f64 = eigenvalues.iter().sum();
        let mut d = 0;
        let mut acc = 0.0;
        while d < eigenvalues.len() && eigenvalues[d] > 0.0 {
            acc += eigenvalues[d];
            d += 1;
            if acc >= self.variance_share * total * (1.0 - 1e-12) {
                break;
            }
        }
        let components = order[..d]
            .iter()
            .map(|&i| {
                let u = eigen.eigenvectors.column(i);
                let lambda = eigen.eigenvalues[i];
                let e = x.transpose() * u / lambda.sqrt();
                e.iter().copied().collect()
            })
            .collect();
        Ok(Pca {
            mean,
            eigenvalues,
            components,
        })
    }
}

impl Pca {
    /// Number of kept components `d`.
    pub fn d(&self) -> usize {
        self.components.len()
    }

    /// All eigenvalues of the sample covariance, descending (numerically zero ones as 0).
    pub fn eigenvalues(&self) -> &[f64] {
        &self.eigenvalues
    }

    /// The eigenvalues `ev_1..ev_d` of the kept components.
    pub fn kept_eigenvalues(&self) -> &[f64] {
        &self.eigenvalues[..self.d()]
    }

    /// The mean of the samples.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The kept unit eigenvectors `e_1..e_d`, each of the samples' length.
    pub fn components(&self) -> &[Vec<f64>] {
        &self.components
    }

    /// The abstract feature expectation `mu = E^T (zeta - mean)`.
    pub fn project(&self, zeta: &[f64]) -> Vec<f64> {
        self.components
            .iter()
            .map(|e| {
                e.iter()
                    .zip(zeta)
                    .zip(&self.mean)
                    .map(|((e, z), m)| e * (z - m))
                    .sum()
            })
            .collect()
    }

    /// `mean + E mu`: the sample that `mu` stands for in the original space.
    pub fn reconstruct(&self, mu: &[f64]) -> Vec<f64> {
        let mut out = self.mean.clone();
        for (e, &m) in self.components.iter().zip(mu) {
            out.iter_mut().zip(e).for_each(|(o, x)| *o += m * x);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hwirl_core::simulator::Rng;

    fn random_samples(tau: usize, n: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = Rng::new(seed);
        (0..tau)
            .map(|_| (0..n).map(|_| rng.next_f64()).collect())
            .collect()
    }

    #[test]
    fn all_components_reconstruct_the_samples() {
        let samples = random_samples(17, 300, 1);
        let pca = PcaConfig {
            variance_share: 1.0,
        }
        .fit(&samples)
        .unwrap();
        assert_eq!(pca.d(), 16, "17 centred samples span 16 dimensions");
        for s in &samples {
            let back = pca.reconstruct(&pca.project(s));
            for (a, b) in back.iter().zip(s) {
                assert!((a - b).abs() < 1e-10);
            }
        }
    }

    #[test]
    fn eigenvalues_descend_are_non_negative_and_vectors_are_orthonormal() {
        let samples = random_samples(17, 200, 2);
        let pca = PcaConfig::default().fit(&samples).unwrap();
        let ev = pca.eigenvalues();
        assert!(ev.windows(2).all(|w| w[0] >= w[1]));
        assert!(ev.iter().all(|&x| x >= 0.0));
        for (i, a) in pca.components().iter().enumerate() {
            for (j, b) in pca.components().iter().enumerate() {
                let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
                let expect = if i == j { 1.0 } else { 0.0 };
                assert!((dot - expect).abs() < 1e-10, "e{i}.e{j} = {dot}");
            }
        }
    }

    #[test]
    fn eigenvalues_equal_the_variance_along_each_component() {
        let samples = random_samples(10, 50, 3);
        let pca = PcaConfig::default().fit(&samples).unwrap();
        for (i, &ev) in pca.kept_eigenvalues().iter().enumerate() {
            let var: f64 = samples
                .iter()
                .map(|s| pca.project(s)[i].powi(2))
                .sum::<f64>()
                / 9.0;
            assert!((var - ev).abs() < 1e-10 * ev.max(1.0), "{var} vs {ev}");
        }
    }

    #[test]
    fn the_share_rule_picks_the_right_d() {
        // Centred data with variances 100, 10, 1 along three axes (and 0 elsewhere):
        // 100/111 = 90.1%, 110/111 = 99.1%, 111/111 = 100%.
        let s = |a: f64, b: f64, c: f64| vec![a * 10.0, b * 10f64.sqrt(), c, 0.0];
        let samples = vec![
            s(1.0, 1.0, 1.0),
            s(-1.0, -1.0, -1.0),
            s(1.0, -1.0, -1.0),
            s(-1.0, 1.0, 1.0),
            s(1.0, 1.0, -1.0),
            s(-1.0, -1.0, 1.0),
            s(1.0, -1.0, 1.0),
            s(-1.0, 1.0, -1.0),
        ];
        let fit = |share| {
            PcaConfig {
                variance_share: share,
            }
            .fit(&samples)
            .unwrap()
        };
        assert_eq!(fit(0.90).d(), 1);
        assert_eq!(fit(0.95).d(), 2);
        assert_eq!(fit(0.991).d(), 3);
        assert_eq!(fit(0.999).d(), 3);
        let ev = fit(0.999).eigenvalues().to_vec();
        let scale = 8.0 / 7.0; // sample covariance divides by tau - 1
        for (got, want) in ev.iter().zip([100.0, 10.0, 1.0]) {
            assert!((got - want * scale).abs() < 1e-9, "{ev:?}");
        }
    }

    #[test]
    fn bad_samples_are_refused() {
        let p = PcaConfig::default();
        assert_eq!(p.fit(&[vec![1.0]]), Err(PcaError::TooFewSamples(1)));
        assert_eq!(
            p.fit(&[vec![1.0, 2.0], vec![1.0]]),
            Err(PcaError::Ragged {
                index: 1,
                found: 1,
                expected: 2
            })
        );
        assert_eq!(
            p.fit(&[vec![1.0], vec![f64::NAN]]),
            Err(PcaError::NotFinite(1))
        );
        assert_eq!(p.fit(&[vec![1.0], vec![1.0]]), Err(PcaError::NoVariance));
        assert_eq!(
            PcaConfig {
                variance_share: 0.0
            }
            .fit(&[vec![1.0], vec![2.0]]),
            Err(PcaError::Share(0.0))
        );
    }
}
