use std::collections::BTreeSet;
use std::path::Path;

use super::*;
use crate::cache::{FileHasher, StageKey};
use crate::config::{self, LoadOptions};

fn pipeline(text: &str, overrides: &[&str]) -> Pipeline {
    let opts = LoadOptions {
        data_root: None,
        overrides: overrides.iter().map(|s| s.to_string()).collect(),
    };
    config::parse(text, "t.toml", Path::new("/tmp"), &opts).expect("valid pipeline")
}

fn ids(plan: &Plan<StageId>) -> Vec<String> {
    plan.stages.iter().map(|s| s.id.to_string()).collect()
}

#[test]
fn the_demo_plans_every_kind_with_dependencies_first() {
    let p = Stages::plan(&pipeline(config::EMBEDDED_DEMO, &[]));
    for (i, s) in p.stages.iter().enumerate() {
        assert!(s.deps.iter().all(|&d| d < i), "{} depends forward", s.id);
        assert_eq!(s.kind, s.id.kind().name());
        assert_eq!(s.version, s.id.kind().version());
    }
    let kinds: BTreeSet<Kind> = p.stages.iter().map(|s| s.id.kind()).collect();
    for k in [
        Kind::Calibrate,
        Kind::Ingest,
        Kind::Characterise,
        Kind::Select,
        Kind::Drive,
        Kind::Navigate,
        Kind::Report,
    ] {
        assert!(kinds.contains(&k), "no {k:?} stage in {:?}", ids(&p));
    }
    let report = p.index(&StageId::Report {}).unwrap();
    assert_eq!(report, p.stages.len() - 1);
    assert_eq!(p.stages[report].deps.len(), p.stages.len() - 1);
    // Every variant reads its drive; a `selected` filter its unit's selection, an `acf` one
    // the characterisation.
    let navigate: Vec<&engine::Stage<StageId>> = p
        .stages
        .iter()
        .filter(|s| s.id.kind() == Kind::Navigate)
        .collect();
    assert!(navigate.len() >= 2);
    for s in navigate {
        let reads = |k: Kind| s.deps.iter().any(|&d| p.stages[d].id.kind() == k);
        assert!(reads(Kind::Drive), "{}", s.id);
        let errors = &s.params["filter"]["errors"];
        if errors == "Selected" {
            assert!(reads(Kind::Select), "{}", s.id);
        } else if errors.get("Acf").is_some() {
            assert!(reads(Kind::Characterise), "{}", s.id);
        }
    }
}

const TWO_UNITS: &str = r#"
[pipeline]
name = "t"
[[unit]]
id = "a"
[unit.static]
simulate = { rate_hz = 100, duration_s = 60, seed = 1, gyro = { wn = "0.1 deg/√h" }, accel = { wn = "0.1 m/s/√h" } }
[[unit]]
id = "b"
[unit.static]
simulate = { rate_hz = 100, duration_s = 60, seed = 2, gyro = { wn = "0.1 deg/√h" }, accel = { wn = "0.1 m/s/√h" } }
[models]
models = ["WN", "WN+RW"]
"#;

#[test]
fn two_units_plan_unit_by_unit_then_across_units() {
    let p = Stages::plan(&pipeline(TWO_UNITS, &[]));
    assert_eq!(
        ids(&p),
        [
            "ingest/a/static",
            "characterise/a",
            "select/a",
            "ingest/b/static",
            "characterise/b",
            "select/b",
            "compare"
        ]
    );
    assert_eq!(p.matching("select"), [2, 5]);
    assert_eq!(p.matching("*/b"), [4, 5]);
    assert_eq!(p.matching("ingest/a/static"), [0]);
    assert_eq!(p.depths(), [0, 1, 2, 0, 1, 2, 3]);
    assert_eq!(p.dependents(3), [4, 5, 6]);
}

#[test]
fn stage_ids_read_back_from_their_text_and_strangers_are_refused() {
    let p = Stages::plan(&pipeline(config::EMBEDDED_DEMO, &[]));
    for s in &p.stages {
        let text = s.id.to_string();
        assert_eq!(text.parse::<StageId>(), Ok(s.id.clone()), "{text}");
    }
    let id = StageId::Navigate {
        drive: "car".into(),
        filter: "extended".into(),
    };
    assert_eq!(id.to_string(), "navigate/car/extended");
    assert_eq!(
        "ingest/imu1/gnss".parse::<StageId>(),
        Ok(StageId::Ingest {
            unit: "imu1".into(),
            role: Role::Gnss
        })
    );
    // A kind, role or field count this driftlab does not know (an edited or foreign lock
    // file) is no stage id.
    for bad in [
        "",
        "selekt/imu1",
        "select",
        "select/imu1/x",
        "ingest/imu1/radar",
        "report/x",
        "joint/",
    ] {
        assert!(bad.parse::<StageId>().is_err(), "{bad}");
    }
}

fn keyed(overrides: &[&str]) -> (Plan<StageId>, Vec<StageKey>) {
    let p = pipeline(config::EMBEDDED_DEMO, overrides);
    let plan = Stages::plan(&p);
    let dir = tempfile::tempdir().unwrap();
    let hasher = FileHasher::open(dir.path().join("h.json"), false).unwrap();
    let k = engine::keys::keys(&plan, &p, &hasher).unwrap();
    (plan, k)
}

#[test]
fn a_changed_filter_parameter_changes_only_that_filter_and_the_report() {
    let (plan, base) = keyed(&[]);
    let filter = plan
        .stages
        .iter()
        .find_map(|s| match &s.id {
            StageId::Navigate { filter, .. } => Some((s.id.to_string(), filter.clone())),
            _ => None,
        })
        .unwrap();
    let (_, changed) = keyed(&[&format!(
        "filter.{}.turn_on_bias={{ gyro = \"10 deg/h\", accel = \"1 mg\" }}",
        filter.1
    )]);
    let differ: Vec<String> = plan
        .stages
        .iter()
        .zip(base.iter().zip(&changed))
        .filter(|(_, (a, b))| a.hex() != b.hex())
        .map(|(s, _)| s.id.to_string())
        .collect();
    // The report also records the overrides, so it changes twice over.
    assert_eq!(differ, [filter.0.as_str(), "report"]);
}

#[test]
fn a_changed_static_model_reaches_everything_downstream_of_that_log_only() {
    let (plan, base) = keyed(&[]);
    let (_, changed) = keyed(&["unit.sim-mems.static.simulate.seed=99"]);
    let log = plan
        .index(&"ingest/sim-mems/static".parse().unwrap())
        .unwrap();
    for (i, s) in plan.stages.iter().enumerate() {
        let downstream = plan.with_ancestors(&[i])[log];
        assert_eq!(base[i].hex() != changed[i].hex(), downstream, "{}", s.id);
    }
}
