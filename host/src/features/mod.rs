//! Features: from demonstrations' state-action frequencies (zeta) to the abstract features
//! of the paper (PCA), the importance rating, linear rewards and feature expectations (mu).
//!
//! | module | what it holds |
//! | --- | --- |
//! | `pca` | abstract features: PCA of demonstration zetas through the Gram matrix, the 99.9% rule |
//! | `map` | feature maps `phi(s, a)`, linear rewards `phi w`, feature expectations, the importance rating |
//!
//! ```
//! use hwirl::features::{FeatureMap, PcaConfig};
//!
//! // Three "zetas" over four pairs; the PCA keeps the directions they vary along.
//! let zetas = vec![
//!     vec![0.5, 0.5, 0.0, 0.0],
//!     vec![0.0, 0.5, 0.5, 0.0],
//!     vec![0.0, 0.0, 0.5, 0.5],
//! ];
//! let pca = PcaConfig::default().fit(&zetas).unwrap();
//! assert_eq!(pca.d(), 2);
//! // With the importance rating each abstract feature is scaled by sqrt(ev).
//! let rated = FeatureMap::from_pca(&pca, true);
//! let plain = FeatureMap::from_pca(&pca, false);
//! let mu = |m: &FeatureMap| m.expectation(&zetas[0]);
//! let ratio = mu(&rated)[0] / mu(&plain)[0];
//! assert!((ratio - pca.eigenvalues()[0].sqrt()).abs() < 1e-9);
//! ```

pub(crate) mod map;
pub(crate) mod pca;

pub use map::{FeatureError, FeatureMap};
pub use pca::{Pca, PcaConfig, PcaError};
