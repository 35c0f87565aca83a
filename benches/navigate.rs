//! Benchmark of the INS/GNSS filter: 30 minutes at 200 Hz (360,000 epochs) of the simulated
//! "straight-with-turns" drive with 1 Hz GNSS and three 60 s outages, with the 39-state
//! filter (3GM+WN+RW per channel plus a turn-on bias) and the 15-state filter (its
//! first-order approximation); and drive0708 (54,857 epochs after dropping repeats) through
//! the drive and navigation stages' numerics with a 39-state layout, with and without the
//! NHC at every IMU epoch, and the filter alone with the NHC, when ../shared/data is present.
//! Targets (issue 6): < 2 s, < 0.7 s, < 0.5 s; with the NHC at every epoch (issue 16):
//! < 0.3 s for the filter on drive0708. Medians of several runs (shared machine).
//! Run: `cargo bench --locked --bench navigate`.

use driftlab::config::pipeline::{DriveSource, FilterErrors, FilterSpec, StartSpec, UnitNavSpec};
use driftlab::nav::constraints::ConstraintOptions;
use driftlab::nav::earth::Geodetic;
use driftlab::nav::ekf::{EkfConfig, Initialisation, run, run_aided};
use driftlab::nav::error_model::{CHANNELS, ErrorModel, LayoutOptions, first_order_approximation};
use driftlab::nav::mechanization::increments_from_log;
use driftlab::nav::outage::{Alignment, GPS_WEEK_S, OutageWindow, Reference};
use driftlab::sim::trajectory::{
    AxisError, GnssSpec, ImuErrors, ImuSampling, TrajectorySpec, simulate_drive,
};
use driftlab::stages::{
    Constraints, DriveData, FilterInput, ModelSource, VariantModel, VariantRun, build_model,
    filter_variant, prepare,
};
use driftlab::stochastic::process::Process;

#[path = "support/timing.rs"]
mod timing;
use timing::time;

const DEG_H: f64 = std::f64::consts::PI / 180.0 / 3600.0;
const UG: f64 = 9.80665e-6;

/// 3GM + WN + RW of a MEMS channel, per sample at `dt` [s] (gyro rad/s, accel m/s²).
fn model(gyro: bool, dt: f64) -> Vec<Process> {
    let (wn, s, rw) = if gyro {
        (
            0.15 * DEG_H * 60.0,
            [3.0, 2.0, 1.5].map(|x| x * DEG_H),
            2.0 * DEG_H / 60.0,
        )
    } else {
        (0.05 / 60.0, [100.0, 60.0, 40.0].map(|x| x * UG), UG)
    };
    vec![
        Process::white_noise_from_density(wn, dt),
        Process::gauss_markov(1.0 / 5.0, s[0] * s[0], dt),
        Process::gauss_markov(1.0 / 50.0, s[1] * s[1], dt),
        Process::gauss_markov(1.0 / 500.0, s[2] * s[2], dt),
        Process::random_walk_from_coefficient(rw, dt),
    ]
}

fn main() {
    let dt = 0.005;
    let models: [Vec<Process>; 6] = std::array::from_fn(|c| model(c < 3, dt));
    let axes: Vec<AxisError> = CHANNELS
        .iter()
        .zip(&models)
        .map(|(id, m)| AxisError {
            id: *id,
            bias: 0.0,
            model: m.clone(),
        })
        .collect();
    let spec =
        TrajectorySpec::straight_with_turns(0.0, Geodetic::from_degrees(30.528, 114.356, 22.0));
    let gnss = GnssSpec {
        rate_hz: 1.0,
        sd_ned_m: [0.5, 0.5, 1.0],
        vel_sd_ned_m_s: None,
        lever_arm_b_m: [0.0; 3],
        seed: 7,
    };
    let drive = simulate_drive(
        &spec,
        &ImuSampling::uniform(200.0),
        ImuErrors::Model {
            axes: &axes,
            seed: 7,
        },
        &gnss,
    )
    .expect("simulated drive");
    let increments = increments_from_log(&drive.imu).expect("increments");
    let init = Initialisation {
        state: drive.truth[0].state,
        pos_sd_ned_m: [0.5, 0.5, 1.0],
        vel_sd_ned_m_s: [0.05; 3],
        att_sd_rpy_rad: [0.1f64.to_radians(), 0.1f64.to_radians(), 1f64.to_radians()],
        sensor_estimates: None,
        coupling: None,
    };
    let outages = [(610.0, 670.0), (1020.0, 1080.0), (1390.0, 1450.0)]
        .map(|(a, b)| OutageWindow::new(a, b).expect("window"));
    let extended = ErrorModel::new(
        &models,
        dt,
        &LayoutOptions::with_turn_on_bias(30.0 * DEG_H, 3000.0 * UG),
    )
    .expect("layout");
    let first_order: [Vec<Process>; 6] =
        std::array::from_fn(|c| first_order_approximation(&models[c], dt));
    let standard = ErrorModel::new(&first_order, dt, &LayoutOptions::default()).expect("layout");
    let config = EkfConfig::default();
    println!("{} epochs at 200 Hz", increments.len());
    for (label, layout) in [
        ("30 min at 200 Hz, 39-state filter, 1 Hz GNSS", &extended),
        ("30 min at 200 Hz, 15-state filter, 1 Hz GNSS", &standard),
    ] {
        assert_eq!(
            layout.n_states(),
            if label.contains("39") { 39 } else { 15 }
        );
        time(label, 7, || {
            std::hint::black_box(
                run(layout, &config, &init, &increments, &drive.gnss, &outages).expect("run"),
            );
        });
    }
    drive0708();
}

/// drive0708 through the drive and navigation stages' numerics with a 39-state explicit
/// layout (the publisher's outage scheme), timed as a whole: increments, start, filter and
/// evaluation.
fn drive0708() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    if !root.join("../shared/data/dynamic/drive0708").is_dir() {
        println!("drive0708: skipped, ../shared/data not found");
        return;
    }
    let p = driftlab::config::load(&root.join("pipelines/drive0708.toml"), &Default::default())
        .expect("pipeline");
    let unit = &p.units[0];
    let nav = p.navigation.as_ref().expect("navigation");
    assert_eq!(nav.drives[0].source, DriveSource::Recorded);
    let (imu, _) =
        driftlab::stages::load_imu(unit.dynamic.as_ref().expect("dynamic")).expect("IMU log");
    let (gnss, _) = driftlab::io::position::read_positions(unit.gnss.as_ref().expect("gnss"))
        .expect("GNSS log");
    let (reference, _) =
        driftlab::io::position::read_positions(unit.reference.as_ref().expect("reference"))
            .expect("reference log");
    let dt = 1.0;
    let filter = FilterSpec {
        name: "extended-39".into(),
        errors: FilterErrors::Explicit(Box::new(std::array::from_fn(|c| model(c < 3, dt)))),
        models_from: None,
        drives: None,
        turn_on_bias_sd: Some([0.05f64.to_radians(), 0.03 * 9.80665]),
        scale_factor: [None, None],
        noise_scale: 1.0,
        tune: None,
        nhc: false,
        zupt: false,
    };
    let source = ModelSource {
        unit: "car",
        characterisation: None,
        selection: None,
        static_stats: None,
        simulated: None,
    };
    let variant = build_model(&filter, &source).expect("layout");
    assert_eq!(variant.model.n_states(), 39);
    let data = DriveData {
        imu,
        gnss,
        reference: Reference::from_fixes(&reference, unit.nav.lever_arm_b_m),
        alignment: Alignment::SolutionToReference,
    };
    // The first outage scheme of issue 16: 15 s every 45 s from GPS second of week
    // 243298.499 (11 windows).
    let week = (data.gnss.fixes[0].time_s / GPS_WEEK_S).floor() * GPS_WEEK_S;
    let windows: Vec<OutageWindow> = (0..11)
        .map(|k| {
            let a = week + 243_298.499 + 45.0 * k as f64;
            OutageWindow::new(a, a + 15.0).expect("window")
        })
        .collect();
    time("drive0708, 39 states, whole stage", 7, || {
        std::hint::black_box(navigate_once(&data, &unit.nav, &windows, &variant));
    });
    // The same with the NHC at every IMU epoch (100 Hz), through the whole stage and the
    // filter alone (the issue-16 target: < 0.3 s).
    let mut nav_nhc = unit.nav.clone();
    nav_nhc.nhc.interval_s = 0.0;
    let with_nhc = VariantModel {
        constraints: Constraints {
            nhc: true,
            zupt: false,
        },
        ..variant
    };
    time(
        "drive0708, 39 states + NHC at 100 Hz, whole stage",
        7,
        || {
            let run = navigate_once(&data, &nav_nhc, &windows, &with_nhc);
            assert!(run.solution.constraint_updates.nhc > 50_000);
            std::hint::black_box(run);
        },
    );
    let start =
        prepare(&data, &nav_nhc, &windows, StartSpec::default_for(false), 0).expect("start");
    let config = EkfConfig {
        lever_arm_b_m: nav_nhc.lever_arm_b_m,
        constraints: ConstraintOptions {
            nhc: Some(nav_nhc.nhc),
            zupt: None,
        },
        ..EkfConfig::default()
    };
    println!("{} increments from the start", start.increments.len());
    time("drive0708, 39 states + NHC at 100 Hz, filter", 7, || {
        let s = run_aided(
            &with_nhc.model,
            &config,
            &start.init,
            &start.increments,
            &data.gnss,
            &windows,
            &[],
        )
        .expect("filter");
        std::hint::black_box(s);
    });
}

/// The drive's start and one variant on it, evaluated.
fn navigate_once(
    data: &DriveData,
    nav: &UnitNavSpec,
    windows: &[OutageWindow],
    variant: &VariantModel,
) -> VariantRun {
    let start = prepare(data, nav, windows, StartSpec::default_for(false), 0).expect("start");
    let input = FilterInput {
        init: &start.init,
        increments: &start.increments,
        gnss: &data.gnss,
        reference: &data.reference,
        alignment: data.alignment,
        windows,
        standstill: &start.standstill,
    };
    filter_variant(&input, nav, variant.clone()).expect("navigate")
}
