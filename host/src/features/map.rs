//! Feature maps over state-action pairs: `phi(s, a)` in `R^k`, linear rewards
//! `r = phi w`, and feature expectations `mu = phi^T zeta - offset`.
//!
//! The abstract features of the paper are the PCA eigenvectors; with the importance
//! rating each feature is scaled by the square root of its eigenvalue, so that the reward
//! is `R(s, a) = sum_i w_i phi_i(s, a) sqrt(ev_i)` (the paper's modification). Rows that
//! are zero on every feature (pairs no demonstration visited) are not stored.

use crate::features::pca::{Pca, PcaConfig, PcaError};
use crate::solve::empirical_zeta;

/// A feature map over `pairs` state-action pairs with `k` features, stored by non-zero
/// rows.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureMap {
    pairs: usize,
    k: usize,
    /// Sorted pair indices of the stored rows.
    rows: Vec<u32>,
    /// `rows.len() x k`, row-major.
    phi: Vec<f64>,
    /// Subtracted from every expectation (the projected mean for PCA features).
    offset: Vec<f64>,
    /// The per-feature scale already applied to `phi` (1, or `sqrt(ev)`).
    scales: Vec<f64>,
}

/// Why a feature map could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// The matrix does not have `pairs x k` entries.
    #[error("feature matrix has {found} entries, expected {pairs} pairs x {k} features")]
    Shape {
        /// Number of pairs.
        pairs: usize,
        /// Number of features.
        k: usize,
        /// Entries found.
        found: usize,
    },
    /// No features at all.
    #[error("a feature map needs at least one feature")]
    Empty,
    /// A value is NaN or infinite.
    #[error("feature value at pair {0} is not finite")]
    NotFinite(usize),
}

impl FeatureMap {
    /// A dense feature map: `phi` holds `pairs x k` values, row-major by pair.
    pub fn dense(pairs: usize, k: usize, phi: Vec<f64>) -> Result<FeatureMap, FeatureError> {
        if k == 0 {
            return Err(FeatureError::Empty);
        }
        if phi.len() != pairs * k {
            return Err(FeatureError::Shape {
                pairs,
                k,
                found: phi.len(),
            });
        }
        if let Some(i) = phi.iter().position(|x| !x.is_finite()) {
            return Err(FeatureError::NotFinite(i / k));
        }
        let mut rows = Vec::new();
        let mut kept = Vec::new();
        for (pair, row) in phi.chunks_exact(k).enumerate() {
            if row.iter().any(|&x| x != 0.0) {
                rows.push(pair as u32);
                kept.extend_from_slice(row);
            }
        }
        Ok(FeatureMap {
            pairs,
            k,
            rows,
            phi: kept,
            offset: vec![0.0; k],
            scales: vec![1.0; k],
        })
    }

    /// The abstract features of a PCA: `phi_i(s, a) = e_i(s, a)`, times `sqrt(ev_i)` with
    /// the importance rating; `mu = phi^T (zeta - mean)`.
    pub fn from_pca(pca: &Pca, importance: bool) -> FeatureMap {
        let k = pca.d();
        let pairs = pca.mean().len();
        let scales: Vec<f64> = if importance {
            pca.kept_eigenvalues().iter().map(|ev| ev.sqrt()).collect()
        } else {
            vec![1.0; k]
        };
        let mut rows = Vec::new();
        let mut phi = Vec::new();
        for pair in 0..pairs {
            if pca.components().iter().any(|e| e[pair] != 0.0) {
                rows.push(pair as u32);
                phi.extend(
                    pca.components()
                        .iter()
                        .zip(&scales)
                        .map(|(e, s)| e[pair] * s),
                );
            }
        }
        let mut map = FeatureMap {
            pairs,
            k,
            rows,
            phi,
            offset: vec![0.0; k],
            scales,
        };
        map.offset = map.raw_expectation(pca.mean());
        map
    }

    /// The paper's abstract features of any tabular MDP, from basis demonstrations: the
    /// zeta of each basis episode ([`crate::solve::empirical_zeta`] with `gamma`), their PCA with
    /// `params`, and its feature map ([`FeatureMap::from_pca`], with or without the
    /// importance rating). Returns the fitted PCA beside the map. This is what
    /// `reproduce` does with the 17 training styles of the highway, for episodes from
    /// anywhere.
    ///
    /// # Errors
    /// The [`PcaError`] of the fit (fewer than two episodes, identical zetas, a share out
    /// of range), or [`PcaError::Episode`] when a state-action pair of an episode is
    /// outside the MDP (an action not below `actions`, a pair `state * actions + action`
    /// not below `pairs`).
    ///
    /// ```
    /// use hwirl::features::{FeatureMap, PcaConfig};
    ///
    /// // Two states, two actions; two basis episodes that stay in different states.
    /// let basis = [vec![(0, 0), (0, 0)], vec![(1, 1), (1, 1)]];
    /// let (map, pca) = FeatureMap::from_basis(&basis, 2, 4, 0.9, &PcaConfig::default(), true).unwrap();
    /// assert_eq!((map.k(), pca.d()), (1, 1));
    /// ```
    pub fn from_basis(
        basis: &[Vec<(usize, usize)>],
        actions: usize,
        pairs: usize,
        gamma: f64,
        params: &PcaConfig,
        importance: bool,
    ) -> Result<(FeatureMap, Pca), PcaError> {
        let samples: Vec<Vec<f64>> = basis
            .iter()
            .enumerate()
            .map(|(index, episode)| {
                empirical_zeta([episode.iter().copied()], actions, pairs, gamma)
                    .map_err(|error| PcaError::Episode { index, error })
            })
            .collect::<Result<_, _>>()?;
        let pca = params.fit(&samples)?;
        Ok((FeatureMap::from_pca(&pca, importance), pca))
    }

    /// Number of features `k`.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Number of pairs.
    pub fn pairs(&self) -> usize {
        self.pairs
    }

    /// The per-feature scales applied (all 1 without importance rating, `sqrt(ev)` with).
    pub fn scales(&self) -> &[f64] {
        &self.scales
    }

    /// Pair indices of the stored (non-zero) rows, ascending.
    pub fn rows(&self) -> &[u32] {
        &self.rows
    }

    /// The feature vector of pair `pair`.
    pub fn phi(&self, pair: usize) -> Vec<f64> {
        match self.rows.binary_search(&(pair as u32)) {
            Ok(r) => self.phi[r * self.k..(r + 1) * self.k].to_vec(),
            Err(_) => vec![0.0; self.k],
        }
    }

    fn raw_expectation(&self, zeta: &[f64]) -> Vec<f64> {
        let mut mu = vec![0.0; self.k];
        for (&pair, row) in self.rows.iter().zip(self.phi.chunks_exact(self.k)) {
            let z = zeta[pair as usize];
            if z != 0.0 {
                mu.iter_mut().zip(row).for_each(|(m, &f)| *m += z * f);
            }
        }
        mu
    }

    /// The feature expectation `mu = phi^T zeta - offset` of an occupancy `zeta`.
    pub fn expectation(&self, zeta: &[f64]) -> Vec<f64> {
        let mut mu = self.raw_expectation(zeta);
        mu.iter_mut().zip(&self.offset).for_each(|(m, o)| *m -= o);
        mu
    }

    /// The linear reward `r(s, a) = phi(s, a) . w` for every pair.
    pub fn reward(&self, w: &[f64]) -> Vec<f64> {
        let mut r = vec![0.0; self.pairs];
        for (&pair, row) in self.rows.iter().zip(self.phi.chunks_exact(self.k)) {
            r[pair as usize] = row.iter().zip(w).map(|(f, w)| f * w).sum();
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn importance_scales_each_feature_by_the_root_of_its_eigenvalue() {
        let samples = vec![
            vec![0.5, 0.5, 0.0, 0.0],
            vec![0.0, 0.5, 0.5, 0.0],
            vec![0.25, 0.25, 0.25, 0.25],
        ];
        let pca = PcaConfig::default().fit(&samples).unwrap();
        let plain = FeatureMap::from_pca(&pca, false);
        let rated = FeatureMap::from_pca(&pca, true);
        for s in &samples {
            let mu = pca.project(s);
            let a = plain.expectation(s);
            let b = rated.expectation(s);
            for i in 0..pca.d() {
                assert!((a[i] - mu[i]).abs() < 1e-12);
                let ev = pca.kept_eigenvalues()[i];
                assert!((b[i] - mu[i] * ev.sqrt()).abs() < 1e-12);
            }
        }
        let w = vec![1.0; pca.d()];
        let r = rated.reward(&w);
        for (pair, &ri) in r.iter().enumerate() {
            let want: f64 = (0..pca.d())
                .map(|i| pca.components()[i][pair] * pca.kept_eigenvalues()[i].sqrt())
                .sum();
            assert!((ri - want).abs() < 1e-12);
        }
    }

    #[test]
    fn basis_features_are_the_pca_of_the_episodes_zetas() {
        let basis = vec![
            vec![(0, 0), (1, 1), (2, 0)],
            vec![(1, 0), (1, 0), (0, 1)],
            vec![(2, 1), (0, 0), (0, 0)],
        ];
        let params = PcaConfig::default();
        let (map, pca) = FeatureMap::from_basis(&basis, 2, 6, 0.9, &params, true).unwrap();
        let zetas: Vec<Vec<f64>> = basis
            .iter()
            .map(|e| empirical_zeta([e.iter().copied()], 2, 6, 0.9).unwrap())
            .collect();
        let want = params.fit(&zetas).unwrap();
        assert_eq!(pca.eigenvalues(), want.eigenvalues());
        assert_eq!(map, FeatureMap::from_pca(&want, true));
        assert_eq!(
            FeatureMap::from_basis(&basis[..1], 2, 6, 0.9, &params, false).unwrap_err(),
            PcaError::TooFewSamples(1)
        );
    }

    #[test]
    fn dense_maps_skip_zero_rows_and_check_shape() {
        let f = FeatureMap::dense(3, 2, vec![1.0, 0.0, 0.0, 0.0, 0.0, 2.0]).unwrap();
        assert_eq!(f.rows(), &[0, 2]);
        assert_eq!(f.phi(1), vec![0.0, 0.0]);
        assert_eq!(f.reward(&[1.0, 1.0]), vec![1.0, 0.0, 2.0]);
        assert_eq!(f.expectation(&[0.5, 0.0, 0.5]), vec![0.5, 1.0]);
        assert!(matches!(
            FeatureMap::dense(3, 2, vec![0.0; 5]),
            Err(FeatureError::Shape { .. })
        ));
        assert_eq!(FeatureMap::dense(3, 0, vec![]), Err(FeatureError::Empty));
        assert_eq!(
            FeatureMap::dense(1, 1, vec![f64::NAN]),
            Err(FeatureError::NotFinite(0))
        );
    }

    /// Regression: `from_basis` was documented to panic on an episode outside the MDP.
    #[test]
    fn basis_episodes_outside_the_mdp_are_an_error_not_a_panic() {
        let basis = vec![vec![(0, 0)], vec![(3, 1)]];
        let e =
            FeatureMap::from_basis(&basis, 2, 6, 0.9, &PcaConfig::default(), false).unwrap_err();
        assert_eq!(
            e,
            PcaError::Episode {
                index: 1,
                error: crate::solve::SolveError::Visit {
                    state: 3,
                    action: 1,
                    actions: 2,
                    pairs: 6
                }
            }
        );
        assert!(
            e.to_string()
                .starts_with("basis episode 1: demonstrated pair (state 3, action 1)"),
            "{e}"
        );
    }
}
