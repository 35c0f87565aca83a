//! The core functions behind the Python package's calls, timed on the series its benchmark
//! (`python/benches/benchmark.py`) simulates, so that the two give the Python overhead:
//! classical Haar WV, the octave Allan variance with EDF intervals and the noise-term reading,
//! and allantools' `oadev` on frequency data. Medians of several runs (the machine is
//! shared). Run: `cargo bench --locked -p driftlab-core --bench python_calls`.

use driftlab_core::sim::simulate_model;
use driftlab_core::stochastic::allan::{
    AllanOptions, CiMethod, ClusterSizes, DataKind, NoiseId, Normalisation, Overlap,
    ReadingOptions, TauGrid, allan_deviation, allan_variance, read_noise_terms,
};
use driftlab_core::stochastic::process::Process;
use driftlab_core::stochastic::wavelet::{LevelConvention, classical_wv, max_levels};

const N: usize = 1_000_000;
const RUNS: usize = 9;

#[path = "../../../benches/support/timing.rs"]
mod timing;
use timing::time;

fn main() {
    let dt = 0.01;
    // driftlab.simulate("WN(N=1e-3)+GM(beta=0.01, sigma=1e-3)+RW(K=1e-5)", N, 100.0, seed=1).
    let model = [
        Process::white_noise_from_density(1e-3, dt),
        Process::gauss_markov(0.01, 1e-6, dt),
        Process::random_walk_from_coefficient(1e-5, dt),
    ];
    let x = simulate_model(&model, N, 1, 0);
    let levels = max_levels(N, LevelConvention::Estimation);
    time(
        "classical Haar WV, all levels (wavelet_variance)",
        RUNS,
        || {
            std::hint::black_box(classical_wv(&x, levels, 0.05));
        },
    );
    let options = AllanOptions {
        clusters: ClusterSizes::Octave,
        normalisation: Normalisation::Correct,
        ci: CiMethod::Edf(NoiseId::Auto),
        alpha: 0.05,
    };
    time("octave AVAR + EDF CIs + terms (allan)", RUNS, || {
        let av = allan_variance(&x, dt, &options).unwrap();
        std::hint::black_box(read_noise_terms(&av, &ReadingOptions::default()));
    });
    time(
        "oadev, frequency data, octave (allantools.oadev)",
        RUNS,
        || {
            std::hint::black_box(
                allan_deviation(
                    &x,
                    DataKind::Frequency,
                    100.0,
                    &TauGrid::Octave,
                    Overlap::Overlapping,
                )
                .unwrap(),
            );
        },
    );
}
