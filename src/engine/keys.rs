//! The cache key of every stage of a plan: kind, `VERSION`, resolved parameters, the
//! content hashes of the files it reads (`file:$data/…`) and the keys of the stages it
//! reads (`select/imu1`), so a change anywhere upstream reaches every stage below it.

use std::collections::BTreeMap;

use super::Id;
use super::plan::{Plan, display_path};
use crate::cache::{CacheError, FileHasher, StageKey};
use crate::config::Pipeline;

/// The key of every stage, in plan order.
///
/// # Errors
/// A file that cannot be read, or a parameter the key cannot hold (a NaN).
pub(crate) fn keys<I: Id>(
    plan: &Plan<I>,
    p: &Pipeline,
    hasher: &FileHasher,
) -> Result<Vec<StageKey>, CacheError> {
    let mut keys: Vec<StageKey> = Vec::with_capacity(plan.stages.len());
    for s in &plan.stages {
        let mut inputs = BTreeMap::new();
        for f in &s.files {
            inputs.insert(format!("file:{}", display_path(f, p)), hasher.hash_file(f)?);
        }
        for &d in &s.deps {
            inputs.insert(plan.stages[d].id.to_string(), keys[d].hex().to_owned());
        }
        keys.push(StageKey::new(s.kind, s.version, &s.params, inputs)?);
    }
    Ok(keys)
}
