//! The lock file next to the pipeline (`<pipeline stem>.lock`, TOML): per stage instance,
//! what ran — kind, algorithm version, key, resolved parameters, input hashes, output
//! object hashes, tool version, when. Like `dvc.lock`: committed with the pipeline, it is
//! the reproducibility record that `status`, `explain` and the report's provenance
//! section read, and the set of objects `gc` keeps.
//!
//! Deterministic: every map is a `BTreeMap`, there is no "written at" stamp, and a stage
//! served from the cache keeps its record's `finished_at`, so re-running an unchanged
//! pipeline rewrites the file byte for byte. Parameters are stored as TOML; a key document
//! can be restored from an entry exactly ([`LockEntry::key_doc`]) because
//! [`KeyDoc::new`](super::KeyDoc::new) only admits values TOML can hold.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::{CacheError, KeyDoc, RunRecord};
use crate::atomic_write::write_atomic;

/// Version of the lock file layout.
pub const LOCK_FORMAT: u32 = 1;

const HEADER: &str = "# driftlab lock file: what each stage ran with and produced.\n\
                      # Written at the end of every run; do not edit.\n\n";

/// The whole lock file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PipelineLock {
    /// [`LOCK_FORMAT`].
    pub format: u32,
    /// driftlab version of the run that wrote the file.
    pub tool_version: String,
    /// blake3 of the pipeline file's text the run read.
    #[serde(default)]
    pub pipeline_blake3: String,
    /// The `--set` overrides of that run.
    #[serde(default)]
    pub overrides: Vec<String>,
    /// Stage instance id (`characterise/imu1`) → entry.
    #[serde(default)]
    pub stages: BTreeMap<String, LockEntry>,
}

/// One stage instance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LockEntry {
    pub kind: String,
    /// Stage algorithm version.
    pub version: u32,
    /// Cache key (blake3 hex).
    pub key: String,
    /// driftlab version that ran the stage (may be older than the file's).
    pub tool_version: String,
    /// When the stage finished (RFC 3339, UTC).
    pub finished_at: String,
    /// Stage wall time [s].
    pub wall_s: f64,
    /// Resolved parameters, as in the key document.
    #[serde(default, skip_serializing_if = "Value::is_null")]
    pub params: Value,
    /// Input name → blake3 hex.
    #[serde(default)]
    pub inputs: BTreeMap<String, String>,
    /// Output name → object hash (blake3 hex).
    #[serde(default)]
    pub outputs: BTreeMap<String, String>,
}

impl LockEntry {
    /// The entry of a run record (fresh or served from the cache).
    pub fn from_record(record: &RunRecord) -> Self {
        LockEntry {
            kind: record.kind.clone(),
            version: record.key_doc.version,
            key: record.key.clone(),
            tool_version: record.tool_version.clone(),
            finished_at: record.finished_at.clone(),
            wall_s: record.wall_s,
            params: record.key_doc.params.clone(),
            inputs: record.key_doc.inputs.clone(),
            outputs: record
                .outputs
                .iter()
                .map(|(name, o)| (name.clone(), o.hash.clone()))
                .collect(),
        }
    }

    /// The key document this entry was run with; diff a new one against it with
    /// [`KeyDoc::diff`] (its key equals `self.key` unless the file was edited).
    pub fn key_doc(&self) -> KeyDoc {
        KeyDoc {
            kind: self.kind.clone(),
            version: self.version,
            params: self.params.clone(),
            inputs: self.inputs.clone(),
        }
    }
}

impl Default for PipelineLock {
    fn default() -> Self {
        PipelineLock {
            format: LOCK_FORMAT,
            tool_version: super::TOOL_VERSION.to_owned(),
            pipeline_blake3: String::new(),
            overrides: Vec::new(),
            stages: BTreeMap::new(),
        }
    }
}

impl PipelineLock {
    /// An empty lock written by this driftlab.
    pub fn new() -> Self {
        Self::default()
    }

    /// The lock file of a pipeline: `pipelines/demo.toml` → `pipelines/demo.lock`.
    pub fn path_for(pipeline: &Path) -> PathBuf {
        pipeline.with_extension("lock")
    }

    /// Record stage instance `id` from its run record (replacing an older entry).
    pub fn insert(&mut self, id: impl Into<String>, record: &RunRecord) {
        self.stages
            .insert(id.into(), LockEntry::from_record(record));
    }

    /// Every object the entries name (the `keep` set of [`Store::gc`](super::Store::gc);
    /// take the union over all lock files that share the cache).
    pub fn referenced_objects(&self) -> BTreeSet<String> {
        self.stages
            .values()
            .flat_map(|e| e.outputs.values().cloned())
            .collect()
    }

    /// The TOML text: a fixed header, then the file's fields and one table per stage
    /// instance in id order.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        Ok(format!("{HEADER}{}", toml::to_string(self)?))
    }

    /// Write the file atomically.
    pub fn write(&self, path: &Path) -> Result<(), CacheError> {
        let text = self.to_toml().map_err(|e| CacheError::Write {
            path: path.to_owned(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
        })?;
        write_atomic(path, text.as_bytes()).map_err(|source| CacheError::Write {
            path: path.to_owned(),
            source,
        })
    }

    /// Read the file; `None` if there is none yet (first run).
    pub fn read(path: &Path) -> Result<Option<Self>, CacheError> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => {
                return Err(CacheError::Read {
                    path: path.to_owned(),
                    source,
                });
            }
        };
        let malformed = |message: String| CacheError::Malformed {
            path: path.to_owned(),
            what: "driftlab lock file",
            message,
        };
        let lock: PipelineLock = toml::from_str(&text).map_err(|e| malformed(e.to_string()))?;
        if lock.format != LOCK_FORMAT {
            return Err(malformed(format!(
                "format {} (this driftlab reads format {LOCK_FORMAT}); delete it and re-run",
                lock.format
            )));
        }
        Ok(Some(lock))
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::super::{LockOptions, StageKey, Store, hash_bytes};
    use super::*;

    fn records(store: &Store, order: &[usize]) -> Vec<(String, RunRecord)> {
        let specs = [
            (
                "characterise/imu1",
                "characterise",
                json!({"allan": {"taus": [1.0, 2.5e-3, 1e300], "octaves": 12},
                       "robust": {"efficiency": 0.6}, "name": "a \"quoted\" é"}),
            ),
            (
                "ingest/imu1",
                "ingest",
                json!({"rate_hz": 100, "path": "static/imu1.csv.gz"}),
            ),
            ("report", "report", Value::Null),
            ("select/gyro", "select", json!([["3GM", "WN"], ["RW"]])),
        ];
        order
            .iter()
            .map(|&i| {
                let (id, kind, params) = &specs[i];
                let inputs = BTreeMap::from([
                    ("static/imu1.csv.gz".to_owned(), hash_bytes(b"log")),
                    (format!("upstream/{i}"), hash_bytes(&[i as u8])),
                ]);
                let key = StageKey::new(kind, 2, params, inputs).unwrap();
                let outs = BTreeMap::from([(format!("{kind}.json"), id.as_bytes().to_vec())]);
                let mut rec = store.put(&key, &outs, 0.125).unwrap();
                rec.finished_at = "2026-08-09T10:00:00Z".into();
                ((*id).to_owned(), rec)
            })
            .collect()
    }

    #[test]
    fn write_read_round_trip_and_restores_the_keys() {
        let dir = tempfile::tempdir().unwrap();
        let store =
            Store::open(dir.path().join("cache"), &LockOptions::exclusive(), |_| {}).unwrap();
        let mut lock = PipelineLock::new();
        for (id, rec) in records(&store, &[0, 1, 2, 3]) {
            lock.insert(id, &rec);
        }
        let path = PipelineLock::path_for(&dir.path().join("demo.toml"));
        assert_eq!(path, dir.path().join("demo.lock"));
        assert_eq!(PipelineLock::read(&path).unwrap(), None);
        lock.write(&path).unwrap();
        let back = PipelineLock::read(&path).unwrap().unwrap();
        assert_eq!(back, lock);
        for (id, entry) in &back.stages {
            let doc = entry.key_doc();
            assert_eq!(StageKey::from_doc(doc.clone()).hex(), entry.key, "{id}");
            assert!(doc.diff(&lock.stages[id].key_doc()).is_empty());
        }
        assert_eq!(back.referenced_objects().len(), 4);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("# driftlab lock file"));
        assert!(text.contains("[stages.\"characterise/imu1\"]"), "{text}");
        assert!(text.contains("efficiency = 0.6"), "{text}");
    }

    #[test]
    fn the_text_is_deterministic() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path(), &LockOptions::exclusive(), |_| {}).unwrap();
        let mut a = PipelineLock::new();
        for (id, rec) in records(&store, &[0, 1, 2, 3]) {
            a.insert(id, &rec);
        }
        let mut b = PipelineLock::new();
        for (id, rec) in records(&store, &[3, 1, 2, 0]) {
            b.insert(id, &rec);
        }
        let text = a.to_toml().unwrap();
        assert_eq!(text, b.to_toml().unwrap());
        // Writing what was read gives the same bytes.
        let path = dir.path().join("p.lock");
        a.write(&path).unwrap();
        let first = std::fs::read(&path).unwrap();
        PipelineLock::read(&path)
            .unwrap()
            .unwrap()
            .write(&path)
            .unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), first);
        // Stage ids in order; within a stage, parameter names in order.
        let ids: Vec<usize> = [
            "[stages.\"characterise/imu1\"]",
            "[stages.\"ingest/imu1\"]",
            "[stages.report]",
            "[stages.\"select/gyro\"]",
        ]
        .iter()
        .map(|id| text.find(id).unwrap())
        .collect();
        assert!(ids.is_sorted(), "{text}");
        assert!(text.find("allan").unwrap() < text.find("robust").unwrap());
    }

    #[test]
    fn a_bad_file_names_its_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.lock");
        std::fs::write(&path, "format = 1\nstages = 3\n").unwrap();
        let e = PipelineLock::read(&path).unwrap_err();
        assert!(matches!(e, CacheError::Malformed { .. }));
        assert!(e.to_string().contains("p.lock"), "{e}");
        std::fs::write(&path, "format = 9\ntool_version = \"9.0.0\"\n").unwrap();
        let e = PipelineLock::read(&path).unwrap_err();
        assert!(e.to_string().contains("format 9"), "{e}");
    }
}
