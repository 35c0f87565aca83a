//! Pure numerics of stochastic error modelling: the process catalogue (`process.rs`) and the
//! analyses of static logs — autocorrelation with the Gauss–Markov fit (`acf.rs`), Allan
//! variance with noise-term readings (`allan.rs`), Haar wavelet variance, classical and robust
//! (`wavelet.rs`) with its model-based covariance (`wv_covariance.rs`), and the contamination
//! test (`contamination.rs`). Slices in, plain structs
//! out; no files, no polars.

pub mod acf;
pub mod allan;
pub mod contamination;
pub mod distributions;
pub mod gmwm;
pub mod low_frequency_gm;
pub mod model;
pub mod physical_model;
pub mod process;
pub mod selection;
pub mod summary_stats;
pub mod wavelet;
pub mod wv_covariance;
