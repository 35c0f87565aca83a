//! Pure numerics of stochastic error modelling. Slices in, plain structs out; no files, no
//! polars.
//!
//! - [`process`]: the one process catalogue (WN, QN, RW, DR, GM/AR1): parameters with their
//!   physical names and units, implied Haar WV and Allan variance, PSD, simulation,
//!   per-sample ↔ continuous-time conversion, state-space form;
//! - [`model`]: a model as data (`3GM+WN+RW`), model sets and presets (`paper-44`);
//! - [`physical_model`]: models given in physical units (datasheets, publications);
//! - [`acf`]: autocorrelation and the first-order Gauss–Markov fit;
//! - [`allan`]: Allan variance with confidence intervals and the noise-term readings;
//! - [`wavelet`]: classical and robust Haar wavelet variance with confidence intervals;
//! - [`wv_covariance`]: the model-based covariance of the Haar WV estimates (for the WIC);
//! - [`contamination`]: the robust-versus-classical contamination test;
//! - [`gmwm`]: the generalised method of wavelet moments;
//! - `nnls`: non-negative least squares (the GMWM's amplitudes, the AVLR fit);
//! - `linalg`: a bounded SVD, symmetric square root and pseudo-inverse, Jacobi scaling;
//! - [`selection`]: the Wavelet Information Criterion and the ranking of a model set;
//! - [`low_frequency_gm`]: a first-order GM from the Allan variance where the ACF sees none;
//! - [`summary_stats`]: percentiles, paired bootstrap ratios, Wilson intervals, ANEES bands;
//! - [`distributions`]: the normal and chi-square quantiles the intervals need.

pub mod acf;
pub mod allan;
pub mod contamination;
pub mod distributions;
pub mod gmwm;
pub(crate) mod linalg;
pub mod low_frequency_gm;
pub mod model;
pub(crate) mod nnls;
pub mod physical_model;
pub mod process;
pub mod selection;
pub mod summary_stats;
pub mod wavelet;
pub mod wv_covariance;
