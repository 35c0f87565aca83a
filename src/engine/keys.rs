//! The cache key of every stage of a plan: kind, `VERSION`, resolved parameters, the
//! content hashes of the files it reads (`file:$data/…`) and the keys of the stages it
//! reads (`select/imu1`), so a change anywhere upstream reaches every stage below it.

use std::collections::BTreeMap;

use super::plan::Plan;
use crate::cache::{CacheError, FileHasher, StageKey};
use crate::config::Pipeline;

/// The input name of a file in key documents: `file:` and its path as the plan writes it.
pub(crate) fn file_input(path: &std::path::Path, p: &Pipeline) -> String {
    format!("file:{}", super::plan::display_path(path, p))
}

/// The key of every stage, in plan order.
///
/// # Errors
/// A file that cannot be read, or a parameter the key cannot hold (a NaN).
pub fn keys(plan: &Plan, p: &Pipeline, hasher: &FileHasher) -> Result<Vec<StageKey>, CacheError> {
    let mut keys: Vec<StageKey> = Vec::with_capacity(plan.stages.len());
    for s in &plan.stages {
        let mut inputs = BTreeMap::new();
        for f in &s.files {
            inputs.insert(file_input(f, p), hasher.hash_file(f)?);
        }
        for &d in &s.deps {
            inputs.insert(plan.stages[d].id.clone(), keys[d].hex().to_owned());
        }
        keys.push(StageKey::new(
            s.kind.name(),
            s.kind.version(),
            &s.params,
            inputs,
        )?);
    }
    Ok(keys)
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::config::{self, LoadOptions};

    fn keyed(overrides: &[&str]) -> (Plan, Vec<StageKey>) {
        let opts = LoadOptions {
            data_root: None,
            overrides: overrides.iter().map(|s| s.to_string()).collect(),
        };
        let p = config::parse(config::EMBEDDED_DEMO, "demo.toml", Path::new("/tmp"), &opts)
            .expect("the demo is valid");
        let plan = Plan::new(&p);
        let dir = tempfile::tempdir().unwrap();
        let hasher = FileHasher::open(dir.path().join("h.json"), false).unwrap();
        let k = keys(&plan, &p, &hasher).unwrap();
        (plan, k)
    }

    #[test]
    fn a_changed_filter_parameter_changes_only_that_filter_and_the_report() {
        let (plan, base) = keyed(&[]);
        let filter = plan
            .stages
            .iter()
            .find(|s| s.kind == super::super::plan::Kind::Navigate)
            .unwrap();
        let name = filter.id.rsplit('/').next().unwrap().to_owned();
        let (_, changed) = keyed(&[&format!(
            "filter.{name}.turn_on_bias={{ gyro = \"10 deg/h\", accel = \"1 mg\" }}"
        )]);
        let differ: Vec<&str> = plan
            .stages
            .iter()
            .zip(base.iter().zip(&changed))
            .filter(|(_, (a, b))| a.hex() != b.hex())
            .map(|(s, _)| s.id.as_str())
            .collect();
        // The report also records the overrides, so it changes twice over.
        assert_eq!(differ, [filter.id.as_str(), "report"]);
    }

    #[test]
    fn a_changed_static_model_reaches_everything_downstream_of_that_log_only() {
        let (plan, base) = keyed(&[]);
        let (_, changed) = keyed(&["unit.sim-mems.static.simulate.seed=99"]);
        for (i, s) in plan.stages.iter().enumerate() {
            let downstream = s.id.starts_with("ingest/sim-mems/static")
                || plan.with_ancestors(&[i])[plan.index("ingest/sim-mems/static").unwrap()];
            assert_eq!(base[i].hex() != changed[i].hex(), downstream, "{}", s.id);
        }
    }
}
