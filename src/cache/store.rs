//! The project-local object store: artefact blobs addressed by their blake3, run records
//! of successful stage executions, and garbage collection.
//!
//! Invariants:
//! - An object `objects/ab/cdef…` holds exactly the bytes whose blake3 is `abcdef…`; it is
//!   written atomically, so it is complete or absent. Reads verify the hash; a corrupt
//!   object is removed (so the stage is recomputed) instead of being served.
//! - A run record `runs/<key>.json` is written only after all its objects are, and only by
//!   [`Store::put`], which a run calls only for a stage that succeeded: failures are never
//!   cached. [`Store::get`] returns a record only if every object it names is intact.
//! - Everything that writes or removes needs the exclusive lock ([`LockMode::Exclusive`]),
//!   held from [`Store::open`] until the store is dropped.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::cache_lock::CacheLock;
use super::file_hash::{FileHasher, hash_file_contents};
use super::{CacheError, KeyDoc, LockMode, LockOptions, StageKey, check_hash, hash_bytes};
use crate::atomic_write::write_atomic;

/// Version of the run record layout; records of another format are misses.
pub const RECORD_FORMAT: u32 = 1;

/// One output of a stage: the object holding it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutputRef {
    /// blake3 hex of the bytes (the object's name).
    pub hash: String,
    /// Length [B].
    pub size: u64,
}

/// The record of one successful stage execution, `runs/<key>.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// [`RECORD_FORMAT`].
    pub format: u32,
    /// Stage kind (also in `key_doc`).
    pub kind: String,
    /// The stage key (blake3 hex of `key_doc`'s canonical JSON).
    pub key: String,
    /// The hashed document, for `explain`. Note: serde_json (without its `float_roundtrip`
    /// feature) may read a 17-digit float back one ulp off, so diff against the lock
    /// file's entry (TOML floats round-trip exactly), and trust `key`, not a re-hash.
    pub key_doc: KeyDoc,
    /// Output name → object.
    pub outputs: BTreeMap<String, OutputRef>,
    /// Wall time of the stage execution [s].
    pub wall_s: f64,
    /// When the stage finished (RFC 3339, UTC).
    pub finished_at: String,
    /// driftlab version that ran it.
    pub tool_version: String,
}

/// What [`Store::gc`] removed and kept.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct GcReport {
    pub objects_removed: u64,
    /// Bytes of the removed objects [B].
    pub object_bytes: u64,
    pub runs_removed: u64,
    pub run_bytes: u64,
    /// Leftover temporary files (killed runs), `tmp/` contents and foreign files.
    pub temp_removed: u64,
    pub temp_bytes: u64,
    pub objects_kept: u64,
    pub runs_kept: u64,
}

impl GcReport {
    /// Files removed, all kinds.
    pub fn files_removed(&self) -> u64 {
        self.objects_removed + self.runs_removed + self.temp_removed
    }

    /// Bytes freed, all kinds [B].
    pub fn bytes_freed(&self) -> u64 {
        self.object_bytes + self.run_bytes + self.temp_bytes
    }
}

impl fmt::Display for GcReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "removed {} ({}), {} ({}), {} ({}); freed {}; kept {}, {}",
            count(self.objects_removed, "object"),
            human_bytes(self.object_bytes),
            count(self.runs_removed, "run record"),
            human_bytes(self.run_bytes),
            count(self.temp_removed, "temporary file"),
            human_bytes(self.temp_bytes),
            human_bytes(self.bytes_freed()),
            count(self.objects_kept, "object"),
            count(self.runs_kept, "run record"),
        )
    }
}

fn count(n: u64, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

/// `1234567` → `1.2 MiB`.
fn human_bytes(b: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = b as f64;
    let mut i = 0;
    while v >= 1024.0 && i + 1 < UNITS.len() {
        v /= 1024.0;
        i += 1;
    }
    if i == 0 {
        format!("{b} B")
    } else {
        format!("{v:.1} {}", UNITS[i])
    }
}

/// An open cache folder, holding its lock. `Sync`: stages running in parallel share one
/// `&Store`.
#[derive(Debug)]
pub struct Store {
    root: PathBuf,
    lock: CacheLock,
}

/// The outcome of checking one object on disk.
enum Check {
    Intact,
    Missing,
    Corrupt,
}

impl Store {
    /// Name of the default cache folder.
    pub const DEFAULT_DIR: &'static str = ".driftlab-cache";

    /// The default cache folder of a pipeline: `.driftlab-cache/` beside the pipeline file.
    pub fn default_dir(pipeline: &Path) -> PathBuf {
        pipeline
            .parent()
            .unwrap_or(Path::new(""))
            .join(Self::DEFAULT_DIR)
    }

    /// Open (creating if needed) the cache folder `root` and take its lock per `opts`.
    /// If another run holds the lock, `on_wait` gets one message before this waits.
    pub fn open(
        root: impl Into<PathBuf>,
        opts: &LockOptions,
        mut on_wait: impl FnMut(&str),
    ) -> Result<Self, CacheError> {
        let root = root.into();
        for dir in [root.join("objects"), root.join("runs"), root.join("tmp")] {
            std::fs::create_dir_all(&dir).map_err(|source| CacheError::Write {
                path: dir.clone(),
                source,
            })?;
        }
        let lock = CacheLock::acquire(&root.join("lock"), opts, &mut on_wait)?;
        Ok(Store { root, lock })
    }

    /// The cache folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Whether this store may write.
    pub fn mode(&self) -> LockMode {
        self.lock.mode()
    }

    /// Scratch folder for stages (e.g. a working directory for an external renderer);
    /// [`Store::gc`] empties it.
    pub fn tmp_dir(&self) -> PathBuf {
        self.root.join("tmp")
    }

    /// A file hasher whose memo lives in this cache (`hashes.json`), read-only if the
    /// store is.
    pub fn file_hasher(&self) -> Result<FileHasher, CacheError> {
        FileHasher::open(
            self.root.join("hashes.json"),
            self.mode() == LockMode::Shared,
        )
    }

    /// Where the object `hash` lives: `objects/ab/cdef…`.
    pub fn object_path(&self, hash: &str) -> Result<PathBuf, CacheError> {
        check_hash(hash)?;
        Ok(self.root.join("objects").join(&hash[..2]).join(&hash[2..]))
    }

    /// Where the run record of `key` lives: `runs/<key>.json`.
    pub fn run_path(&self, key: &str) -> Result<PathBuf, CacheError> {
        check_hash(key)?;
        Ok(self.root.join("runs").join(format!("{key}.json")))
    }

    /// Store `bytes` as an object (no-op if an intact copy exists; a corrupt one is
    /// replaced). Exclusive lock only.
    pub fn write_object(&self, bytes: &[u8]) -> Result<OutputRef, CacheError> {
        self.require_writable("write_object", true)?;
        let hash = hash_bytes(bytes);
        let size = bytes.len() as u64;
        let path = self.object_path(&hash)?;
        match check_object(&path, &hash, Some(size))? {
            Check::Intact => {}
            Check::Missing | Check::Corrupt => {
                write_atomic(&path, bytes).map_err(|source| CacheError::Write {
                    path: path.clone(),
                    source,
                })?;
            }
        }
        Ok(OutputRef { hash, size })
    }

    /// The bytes of object `hash`, verified: a corrupt object is reported as
    /// [`CacheError::CorruptObject`] (the next write of it replaces it), an absent one as
    /// [`CacheError::MissingObject`].
    pub fn read_object(&self, hash: &str) -> Result<Vec<u8>, CacheError> {
        let path = self.object_path(hash)?;
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(CacheError::MissingObject {
                    hash: hash.to_owned(),
                    path,
                });
            }
            Err(source) => return Err(CacheError::Read { path, source }),
        };
        let actual = hash_bytes(&bytes);
        if actual != hash {
            return Err(CacheError::CorruptObject {
                hash: hash.to_owned(),
                actual,
                path,
            });
        }
        Ok(bytes)
    }

    /// The run record of `key` if the stage is cached: the record parses and every output
    /// object exists with the right hash. A corrupt object or record is a miss: the stage is
    /// recomputed and [`Store::put`] replaces it (atomically, so concurrent readers see the
    /// old or the new file, never a removal in between).
    pub fn get(&self, key: &str) -> Result<Option<RunRecord>, CacheError> {
        let path = self.run_path(key)?;
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(CacheError::Read { path, source }),
        };
        let record = match serde_json::from_slice::<RunRecord>(&bytes) {
            Ok(r) if r.format == RECORD_FORMAT => r,
            // Another layout (older/newer driftlab): a miss; `put` will replace it.
            Ok(_) => return Ok(None),
            Err(_) => return Ok(None),
        };
        let consistent = record.key == key
            && record.kind == record.key_doc.kind
            && record.outputs.values().all(|o| super::is_hash(&o.hash));
        if !consistent {
            return Ok(None);
        }
        for out in record.outputs.values() {
            let obj = self.object_path(&out.hash)?;
            match check_object(&obj, &out.hash, Some(out.size))? {
                Check::Intact => {}
                Check::Missing | Check::Corrupt => return Ok(None),
            }
        }
        Ok(Some(record))
    }

    /// Record a successful stage execution: write every output as an object, then the
    /// run record. `wall_s` is the stage's wall time [s] (non-finite values are stored as
    /// 0). Exclusive lock only. Call it only for a stage that succeeded.
    pub fn put(
        &self,
        key: &StageKey,
        outputs: &BTreeMap<String, Vec<u8>>,
        wall_s: f64,
    ) -> Result<RunRecord, CacheError> {
        self.require_writable("put", true)?;
        let mut refs = BTreeMap::new();
        for (name, bytes) in outputs {
            refs.insert(name.clone(), self.write_object(bytes)?);
        }
        let record = RunRecord {
            format: RECORD_FORMAT,
            kind: key.kind().to_owned(),
            key: key.hex().to_owned(),
            key_doc: key.doc().clone(),
            outputs: refs,
            wall_s: if wall_s.is_finite() { wall_s } else { 0.0 },
            finished_at: super::timestamp::now_utc(),
            tool_version: super::TOOL_VERSION.to_owned(),
        };
        let path = self.run_path(key.hex())?;
        let json = serde_json::to_vec_pretty(&record).expect("a run record always serialises");
        write_atomic(&path, &json).map_err(|source| CacheError::Write {
            path: path.clone(),
            source,
        })?;
        Ok(record)
    }

    /// Every object named by a run record in the store (a `keep` set for a gc that only
    /// removes orphans and temporary files).
    pub fn referenced_objects(&self) -> Result<BTreeSet<String>, CacheError> {
        let mut set = BTreeSet::new();
        for (_, path) in list(&self.root.join("runs"))? {
            if let Some(r) = read_record(&path) {
                set.extend(r.outputs.into_values().map(|o| o.hash));
            }
        }
        Ok(set)
    }

    /// Remove every object not in `keep`, every run record that names an object not in
    /// `keep` (or does not parse), leftover temporary files (`.NAME.tmp-XXXXXX` of a killed
    /// run) and the contents of `tmp/`. Exclusive lock only: no run can be writing.
    pub fn gc(&self, keep: &BTreeSet<String>) -> Result<GcReport, CacheError> {
        self.require_writable("gc", false)?;
        let mut report = GcReport::default();
        let objects = self.root.join("objects");
        for (fan, fan_path) in list(&objects)? {
            if !fan_path.is_dir() {
                report.temp_bytes += self.remove(&fan_path)?;
                report.temp_removed += 1;
                continue;
            }
            for (name, path) in list(&fan_path)? {
                let hash = format!("{fan}{name}");
                let is_object = super::is_hash(&hash) && path.is_file();
                if is_object && keep.contains(&hash) {
                    report.objects_kept += 1;
                } else if is_object {
                    report.object_bytes += self.remove(&path)?;
                    report.objects_removed += 1;
                } else {
                    report.temp_bytes += self.remove(&path)?;
                    report.temp_removed += 1;
                }
            }
            // Empty fan-out folders go; a non-empty one stays (remove_dir refuses).
            let _ = std::fs::remove_dir(&fan_path);
        }
        for (name, path) in list(&self.root.join("runs"))? {
            let is_record =
                name.strip_suffix(".json").is_some_and(super::is_hash) && path.is_file();
            if !is_record {
                report.temp_bytes += self.remove(&path)?;
                report.temp_removed += 1;
                continue;
            }
            let kept = read_record(&path)
                .is_some_and(|r| r.outputs.values().all(|o| keep.contains(&o.hash)));
            if kept {
                report.runs_kept += 1;
            } else {
                report.run_bytes += self.remove(&path)?;
                report.runs_removed += 1;
            }
        }
        for (_, path) in list(&self.tmp_dir())? {
            report.temp_bytes += self.remove(&path)?;
            report.temp_removed += 1;
        }
        for (name, path) in list(&self.root)? {
            if name.starts_with('.') && name.contains(".tmp-") {
                report.temp_bytes += self.remove(&path)?;
                report.temp_removed += 1;
            }
        }
        Ok(report)
    }

    /// Writing needs the exclusive lock or a delegation of it; removing (`gc`) the lock
    /// itself (`delegated_ok` false).
    fn require_writable(
        &self,
        operation: &'static str,
        delegated_ok: bool,
    ) -> Result<(), CacheError> {
        match self.mode() {
            LockMode::Exclusive => Ok(()),
            LockMode::Delegated if delegated_ok => Ok(()),
            LockMode::Shared | LockMode::Delegated => Err(CacheError::ReadOnly {
                path: self.root.clone(),
                operation,
            }),
        }
    }

    /// Remove a file or a whole folder; its size in bytes.
    fn remove(&self, path: &Path) -> Result<u64, CacheError> {
        let size = disk_size(path);
        let result = if path.is_dir() {
            std::fs::remove_dir_all(path)
        } else {
            std::fs::remove_file(path)
        };
        result.map_err(|source| CacheError::Remove {
            path: path.to_owned(),
            source,
        })?;
        Ok(size)
    }
}

/// Whether the object at `path` holds the bytes of `hash` (the size, when known, is
/// checked first so a truncated object is caught without reading it).
fn check_object(path: &Path, hash: &str, size: Option<u64>) -> Result<Check, CacheError> {
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Check::Missing),
        Err(source) => {
            return Err(CacheError::Read {
                path: path.to_owned(),
                source,
            });
        }
    };
    if !meta.is_file() {
        return Ok(Check::Corrupt);
    }
    if size.is_some_and(|s| s != meta.len()) {
        return Ok(Check::Corrupt);
    }
    Ok(if hash_file_contents(path)? == hash {
        Check::Intact
    } else {
        Check::Corrupt
    })
}

fn read_record(path: &Path) -> Option<RunRecord> {
    serde_json::from_slice(&std::fs::read(path).ok()?).ok()
}

/// The entries of a folder as (file name, path), sorted by name; an absent folder is empty.
fn list(dir: &Path) -> Result<Vec<(String, PathBuf)>, CacheError> {
    let read_err = |source| CacheError::Read {
        path: dir.to_owned(),
        source,
    };
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(read_err(e)),
    };
    let mut out = Vec::new();
    for entry in entries {
        let entry = entry.map_err(read_err)?;
        out.push((
            entry.file_name().to_string_lossy().into_owned(),
            entry.path(),
        ));
    }
    out.sort();
    Ok(out)
}

/// Bytes under `path` (a file, or a folder walked recursively; links not followed).
fn disk_size(path: &Path) -> u64 {
    let Ok(meta) = std::fs::symlink_metadata(path) else {
        return 0;
    };
    if !meta.is_dir() {
        return meta.len();
    }
    std::fs::read_dir(path)
        .map(|entries| entries.flatten().map(|e| disk_size(&e.path())).sum())
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::mpsc;
    use std::time::Duration;

    use serde_json::json;

    use super::*;

    fn open(root: &Path) -> Store {
        Store::open(root, &LockOptions::exclusive(), |m| {
            panic!("unexpected wait: {m}")
        })
        .unwrap()
    }

    fn key(n: u32) -> StageKey {
        StageKey::new("characterise", 1, &json!({ "n": n }), BTreeMap::new()).unwrap()
    }

    fn outputs(pairs: &[(&str, &[u8])]) -> BTreeMap<String, Vec<u8>> {
        pairs
            .iter()
            .map(|(n, b)| ((*n).to_owned(), b.to_vec()))
            .collect()
    }

    #[test]
    fn put_then_get_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let store = open(dir.path());
        let k = key(1);
        assert_eq!(store.get(k.hex()).unwrap(), None);
        let outs = outputs(&[
            ("acf.json", b"{\"acf\":[1,0.5]}"),
            ("allan.csv", b"tau,av\n"),
        ]);
        let put = store.put(&k, &outs, 1.25).unwrap();
        let got = store.get(k.hex()).unwrap().expect("a hit");
        assert_eq!(got, put);
        assert_eq!(got.key, k.hex());
        assert_eq!(&got.key_doc, k.doc());
        assert_eq!(got.wall_s, 1.25);
        assert_eq!(got.tool_version, super::super::TOOL_VERSION);
        for (name, bytes) in &outs {
            let r = &got.outputs[name];
            assert_eq!(r.size, bytes.len() as u64);
            assert_eq!(&store.read_object(&r.hash).unwrap(), bytes);
        }
        // Layout: objects/ab/cdef…, runs/<key>.json.
        let h = &got.outputs["acf.json"].hash;
        assert!(
            dir.path()
                .join("objects")
                .join(&h[..2])
                .join(&h[2..])
                .is_file()
        );
        assert!(
            dir.path()
                .join("runs")
                .join(format!("{}.json", k.hex()))
                .is_file()
        );
        // A reopened store (next run) still hits; identical outputs share one object.
        drop(store);
        let store = open(dir.path());
        assert!(store.get(k.hex()).unwrap().is_some());
        let again = store.put(&key(2), &outs, 0.5).unwrap();
        assert_eq!(again.outputs, got.outputs);
        assert_eq!(store.referenced_objects().unwrap().len(), 2);
    }

    #[test]
    fn a_corrupted_object_is_a_miss_and_the_next_write_replaces_it() {
        let dir = tempfile::tempdir().unwrap();
        let store = open(dir.path());
        let k = key(1);
        let rec = store
            .put(&k, &outputs(&[("a", b"hello"), ("b", b"world")]), 1.0)
            .unwrap();
        let obj = store.object_path(&rec.outputs["b"].hash).unwrap();
        std::fs::write(&obj, b"w0rld").unwrap(); // same size, other bytes
        assert_eq!(store.get(k.hex()).unwrap(), None);
        assert!(store.object_path(&rec.outputs["a"].hash).unwrap().exists());
        // Recomputing the stage replaces the corrupt bytes.
        store
            .put(&k, &outputs(&[("a", b"hello"), ("b", b"world")]), 1.0)
            .unwrap();
        assert_eq!(std::fs::read(&obj).unwrap(), b"world");
        assert!(store.get(k.hex()).unwrap().is_some());
        // read_object verifies too.
        std::fs::write(&obj, b"truncated").unwrap();
        let e = store.read_object(&rec.outputs["b"].hash).unwrap_err();
        assert!(matches!(e, CacheError::CorruptObject { .. }), "{e}");
        std::fs::remove_file(&obj).unwrap();
        let e = store.read_object(&rec.outputs["b"].hash).unwrap_err();
        assert!(matches!(e, CacheError::MissingObject { .. }), "{e}");
    }

    #[test]
    fn a_missing_object_or_a_damaged_record_is_a_miss() {
        let dir = tempfile::tempdir().unwrap();
        let store = open(dir.path());
        let k = key(1);
        let rec = store.put(&k, &outputs(&[("a", b"hello")]), 1.0).unwrap();
        std::fs::remove_file(store.object_path(&rec.outputs["a"].hash).unwrap()).unwrap();
        assert_eq!(store.get(k.hex()).unwrap(), None);
        // A record that does not parse (or is another key's) is a miss, and `put` replaces it.
        let k2 = key(2);
        store.put(&k2, &outputs(&[("a", b"x")]), 1.0).unwrap();
        let run = store.run_path(k2.hex()).unwrap();
        std::fs::write(&run, b"{\"format\":1,").unwrap();
        assert_eq!(store.get(k2.hex()).unwrap(), None);
        store.put(&k2, &outputs(&[("a", b"x")]), 1.0).unwrap();
        assert!(store.get(k2.hex()).unwrap().is_some());
        let k3 = key(3);
        store.put(&k3, &outputs(&[("a", b"y")]), 1.0).unwrap();
        std::fs::copy(store.run_path(k3.hex()).unwrap(), &run).unwrap();
        assert_eq!(store.get(k2.hex()).unwrap(), None);
        assert!(store.get("../../etc/passwd").is_err());
    }

    #[test]
    fn a_stage_with_no_outputs_is_cached_too() {
        let dir = tempfile::tempdir().unwrap();
        let store = open(dir.path());
        store.put(&key(1), &BTreeMap::new(), 0.0).unwrap();
        assert!(store.get(key(1).hex()).unwrap().unwrap().outputs.is_empty());
    }

    /// What a run killed by SIGKILL mid-write leaves: write_atomic's temporary beside the
    /// target, and scratch files under tmp/.
    fn leave_debris(store: &Store, hash: &str, key: &str) -> Vec<PathBuf> {
        let obj = store.object_path(hash).unwrap();
        let unfinished = hash_bytes(b"never finished");
        let debris = vec![
            obj.with_file_name(format!(".{}.tmp-99999", &hash[2..])),
            store
                .object_path(&unfinished)
                .unwrap()
                .with_file_name(format!(".{}.tmp-4242", &unfinished[2..])),
            store
                .run_path(key)
                .unwrap()
                .with_file_name(format!(".{key}.json.tmp-99999")),
            store.tmp_dir().join("stage-scratch/partial.svg"),
            store.root().join(".hashes.json.tmp-99999"),
        ];
        for d in &debris {
            std::fs::create_dir_all(d.parent().unwrap()).unwrap();
            std::fs::write(d, b"partial").unwrap();
        }
        debris
    }

    #[test]
    fn leftover_temporary_files_are_ignored_and_gc_removes_them() {
        let dir = tempfile::tempdir().unwrap();
        let store = open(dir.path());
        let k = key(1);
        let rec = store.put(&k, &outputs(&[("a", b"hello")]), 1.0).unwrap();
        let hash = &rec.outputs["a"].hash;
        let debris = leave_debris(&store, hash, k.hex());
        assert_eq!(store.get(k.hex()).unwrap(), Some(rec.clone()));
        assert_eq!(store.read_object(hash).unwrap(), b"hello");
        let report = store.gc(&BTreeSet::from([hash.clone()])).unwrap();
        assert_eq!(report.temp_removed, 5, "{report}");
        assert_eq!(report.temp_bytes, 5 * 7);
        assert_eq!((report.objects_removed, report.runs_removed), (0, 0));
        assert_eq!((report.objects_kept, report.runs_kept), (1, 1));
        for d in &debris {
            assert!(!d.exists(), "{} survived", d.display());
        }
        assert!(store.tmp_dir().is_dir());
        assert_eq!(store.get(k.hex()).unwrap(), Some(rec));
    }

    #[test]
    fn gc_keeps_referenced_objects_and_removes_the_rest() {
        let dir = tempfile::tempdir().unwrap();
        let store = open(dir.path());
        let old = store
            .put(&key(1), &outputs(&[("a", b"old result")]), 1.0)
            .unwrap();
        let cur = store
            .put(&key(2), &outputs(&[("a", b"new"), ("b", b"shared")]), 1.0)
            .unwrap();
        let also = store
            .put(&key(3), &outputs(&[("b", b"shared")]), 1.0)
            .unwrap();
        let keep: BTreeSet<String> = cur.outputs.values().map(|o| o.hash.clone()).collect();
        let old_obj = store.object_path(&old.outputs["a"].hash).unwrap();
        let old_run_bytes = std::fs::metadata(store.run_path(&old.key).unwrap())
            .unwrap()
            .len();
        let report = store.gc(&keep).unwrap();
        assert_eq!(report.objects_removed, 1);
        assert_eq!(report.object_bytes, b"old result".len() as u64);
        assert_eq!(report.runs_removed, 1);
        assert_eq!(report.run_bytes, old_run_bytes);
        assert_eq!((report.objects_kept, report.runs_kept), (2, 2));
        assert_eq!(report.files_removed(), 2);
        assert_eq!(report.bytes_freed(), 10 + old_run_bytes);
        assert!(
            report
                .to_string()
                .starts_with("removed 1 object (10 B), 1 run record (")
        );
        assert!(!old_obj.exists());
        assert_eq!(store.get(&old.key).unwrap(), None);
        assert_eq!(store.get(&cur.key).unwrap(), Some(cur));
        assert_eq!(store.get(&also.key).unwrap(), Some(also));
        // Keeping everything the records name removes nothing more.
        let report = store.gc(&store.referenced_objects().unwrap()).unwrap();
        assert_eq!(report.files_removed(), 0);
        // An empty keep set empties the cache.
        let report = store.gc(&BTreeSet::new()).unwrap();
        assert_eq!((report.objects_removed, report.runs_removed), (2, 2));
        assert!(
            std::fs::read_dir(dir.path().join("objects"))
                .unwrap()
                .next()
                .is_none()
        );
    }

    #[test]
    fn a_second_opener_waits_until_the_first_is_done() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().to_owned();
        let first = open(&root);
        let done = AtomicBool::new(false);
        let (waiting_tx, waiting_rx) = mpsc::channel::<String>();
        std::thread::scope(|s| {
            let second = s.spawn(|| {
                let store = Store::open(&root, &LockOptions::exclusive(), |m| {
                    waiting_tx.send(m.to_owned()).unwrap();
                })
                .unwrap();
                // Only after the first store was dropped.
                assert!(done.load(Ordering::SeqCst));
                store
                    .put(&key(2), &outputs(&[("a", b"second")]), 0.0)
                    .unwrap();
            });
            let message = waiting_rx.recv_timeout(Duration::from_secs(20)).unwrap();
            assert!(message.contains("waiting for the cache lock"), "{message}");
            assert!(
                message.contains(&format!("pid {}", std::process::id())),
                "{message}"
            );
            first
                .put(&key(1), &outputs(&[("a", b"first")]), 0.0)
                .unwrap();
            done.store(true, Ordering::SeqCst);
            drop(first);
            second.join().unwrap();
        });
        let store = open(&root);
        assert!(store.get(key(1).hex()).unwrap().is_some());
        assert!(store.get(key(2).hex()).unwrap().is_some());
    }

    #[test]
    fn a_timeout_gives_busy_and_shared_stores_read_together() {
        let dir = tempfile::tempdir().unwrap();
        let first = open(dir.path());
        let quick = LockOptions::exclusive().with_timeout(Duration::from_millis(50));
        let mut told = Vec::new();
        let e = Store::open(dir.path(), &quick, |m| told.push(m.to_owned())).unwrap_err();
        match &e {
            CacheError::Busy {
                holder, waited_s, ..
            } => {
                assert!(holder.as_deref().unwrap().starts_with("pid "), "{e}");
                assert!(*waited_s >= 0.05);
            }
            other => panic!("{other}"),
        }
        assert_eq!(told.len(), 1);
        let now = LockOptions::shared().with_timeout(Duration::ZERO);
        assert!(matches!(
            Store::open(dir.path(), &now, |_| {}),
            Err(CacheError::Busy { .. })
        ));
        first.put(&key(1), &outputs(&[("a", b"x")]), 0.0).unwrap();
        drop(first);
        // Two readers at once; a writer cannot join them.
        let r1 = Store::open(dir.path(), &now, |_| {}).unwrap();
        let r2 = Store::open(dir.path(), &now, |_| {}).unwrap();
        let none = LockOptions::exclusive().with_timeout(Duration::ZERO);
        let e = Store::open(dir.path(), &none, |_| {}).unwrap_err();
        assert!(matches!(&e, CacheError::Busy { holder: None, .. }), "{e}");
        assert!(r1.get(key(1).hex()).unwrap().is_some());
        assert!(matches!(
            r2.put(&key(2), &BTreeMap::new(), 0.0),
            Err(CacheError::ReadOnly { .. })
        ));
        assert!(matches!(
            r2.gc(&BTreeSet::new()),
            Err(CacheError::ReadOnly { .. })
        ));
        // A reader does not remove a corrupt object; it only misses.
        let rec = r1.get(key(1).hex()).unwrap().unwrap();
        let obj = r1.object_path(&rec.outputs["a"].hash).unwrap();
        std::fs::write(&obj, b"y").unwrap();
        assert_eq!(r1.get(key(1).hex()).unwrap(), None);
        assert!(obj.exists());
    }

    #[test]
    fn parallel_puts_of_identical_outputs_do_not_collide() {
        let dir = tempfile::tempdir().unwrap();
        let store = open(dir.path());
        let big = vec![7u8; 1 << 20];
        std::thread::scope(|s| {
            for n in 0..8 {
                let (store, big) = (&store, &big);
                s.spawn(move || store.put(&key(n), &outputs(&[("log", big)]), 0.0).unwrap());
            }
        });
        for n in 0..8 {
            assert!(store.get(key(n).hex()).unwrap().is_some());
        }
    }

    const CHILD_ENV: &str = "DRIFTLAB_CACHE_TEST_CHILD_ROOT";

    /// Not a test on its own: run as a child process by the test below, it holds the lock
    /// of the cache named in the environment until killed.
    #[test]
    fn lock_holder_child() {
        let Some(root) = std::env::var_os(CHILD_ENV) else {
            return;
        };
        let root = PathBuf::from(root);
        let _store = open(&root);
        std::fs::write(root.join("child-holds-lock"), b"").unwrap();
        std::thread::sleep(Duration::from_secs(60));
    }

    #[test]
    fn another_process_is_locked_out_until_it_dies() {
        let dir = tempfile::tempdir().unwrap();
        let mut child = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "cache::store::tests::lock_holder_child",
                "--nocapture",
            ])
            .env(CHILD_ENV, dir.path())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let marker = dir.path().join("child-holds-lock");
        let start = std::time::Instant::now();
        while !marker.exists() {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "the child never locked"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        let now = LockOptions::exclusive().with_timeout(Duration::ZERO);
        let e = Store::open(dir.path(), &now, |_| {}).unwrap_err();
        let pid = format!("pid {}", child.id());
        assert!(
            matches!(&e, CacheError::Busy { holder: Some(h), .. } if h.starts_with(&pid)),
            "{e}"
        );
        // SIGKILL: the OS releases the lock; no stale lock file blocks the next run.
        child.kill().unwrap();
        child.wait().unwrap();
        let soon = LockOptions::exclusive().with_timeout(Duration::from_secs(10));
        Store::open(dir.path(), &soon, |_| {}).unwrap();
    }

    #[test]
    fn default_dir_is_beside_the_pipeline_and_bytes_read_humanly() {
        assert_eq!(
            Store::default_dir(Path::new("pipelines/demo.toml")),
            Path::new("pipelines/.driftlab-cache")
        );
        assert_eq!(
            Store::default_dir(Path::new("demo.toml")),
            Path::new(".driftlab-cache")
        );
        assert_eq!(human_bytes(10), "10 B");
        assert_eq!(human_bytes(1536), "1.5 KiB");
        assert_eq!(human_bytes(3 << 30), "3.0 GiB");
    }
}
