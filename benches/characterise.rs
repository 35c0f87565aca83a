//! Benchmark of the static-log analyses on 1,000,000 samples: each analysis on one axis, then
//! the whole characterisation stage on six axes in parallel. Medians of several runs (the
//! machine is shared). Run: `cargo bench --locked --bench characterise` (no data needed).

use driftlab::config;
use driftlab::imu_log::{Axis, ChannelId, Sensor};
use driftlab::sim::simulate_model;
use driftlab::sim::static_log::{AxisSpec, StaticSpec, simulate_static};
use driftlab::stages::characterise;
use driftlab::stochastic::acf::{GmFitOptions, acf_and_gauss_markov_fit};
use driftlab::stochastic::allan::{AllanOptions, allan_variance};
use driftlab::stochastic::process::Process;
use driftlab::stochastic::wavelet::{LevelConvention, Tuning, classical_wv, max_levels, robust_wv};

const N: usize = 1_000_000;
const RUNS: usize = 7;

#[path = "support/timing.rs"]
mod timing;
use timing::time;

fn main() {
    let dt = 0.01;
    let model = [
        Process::white_noise_from_density(1e-3, dt),
        Process::gauss_markov(0.01, 1e-6, dt),
        Process::random_walk_from_coefficient(1e-5, dt),
    ];
    let x = simulate_model(&model, N, 1, 0);
    let levels = max_levels(N, LevelConvention::Estimation);
    time("classical Haar WV, all levels, 1 axis", RUNS, || {
        std::hint::black_box(classical_wv(&x, levels, 0.05));
    });
    time("robust Haar WV (eff 0.6), all levels, 1 axis", RUNS, || {
        std::hint::black_box(robust_wv(&x, levels, 0.05, 0.6, Tuning::Correct));
    });
    time("octave Allan variance + EDF CIs, 1 axis", RUNS, || {
        std::hint::black_box(allan_variance(&x, dt, &AllanOptions::default()).unwrap());
    });
    time("ACF by FFT + GM fit (default lags), 1 axis", RUNS, || {
        std::hint::black_box(acf_and_gauss_markov_fit(&x, dt, &GmFitOptions::default()).unwrap());
    });

    let axes = [Sensor::Gyro, Sensor::Accel]
        .into_iter()
        .flat_map(|sensor| Axis::ALL.map(|axis| ChannelId { sensor, axis }))
        .map(|id| AxisSpec {
            id,
            bias: 0.0,
            model: model.to_vec(),
        })
        .collect();
    let log = simulate_static(&StaticSpec {
        rate_hz: 100.0,
        samples: N,
        seed: 2,
        axes,
        gravity_m_s2: None,
    });
    let spec = config::parse(
        "[pipeline]\nname = \"b\"\n[[unit]]\nid = \"u\"\n[unit.static.simulate]\nrate_hz = 100\nsamples = 256\n[unit.static.simulate.gyro]\nwn = \"1 deg/√h\"\n",
        "bench",
        std::path::Path::new("."),
        &config::LoadOptions::default(),
    )
    .expect("bench pipeline")
    .analysis;
    time("characterise stage, 6 axes in parallel", RUNS, || {
        std::hint::black_box(characterise(&log, &spec).unwrap());
    });
}
