//! What stages produce and how later stages read it: [`Outputs`] (a typed result as CBOR,
//! a text and files under the output folder), [`Results`] (every stage's outputs during a
//! run, read from the cache on demand) and [`Memo`] (large in-memory values, such as logs,
//! shared by the stages of one run without being cached).
//!
//! Later stages always read an upstream result from its CBOR bytes, whether it was just
//! computed or read from the cache, so a run gives the same numbers however much of it was
//! cached.

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex};

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::cache::{CacheError, RunRecord, Store};

/// Object names of a stage's run record: `result`, `text` and `files/<relative path>`.
const RESULT: &str = "result";
const TEXT: &str = "text";
const FILES: &str = "files/";

/// What one stage instance produced.
#[derive(Debug, Default)]
pub struct Outputs {
    /// The typed result, as CBOR (which keeps every f64 bit for bit, NaN and infinities
    /// included), that later stages and the summary read.
    pub result: Vec<u8>,
    /// Its part of `summary.txt`.
    pub text: String,
    /// Files under the output folder: relative path (with `/`) → bytes.
    pub files: Vec<(String, Vec<u8>)>,
}

impl Outputs {
    /// Outputs holding `result`.
    pub fn new<T: Serialize + ?Sized>(result: &T) -> Self {
        let mut bytes = Vec::new();
        ciborium::into_writer(result, &mut bytes).expect("stage results serialise");
        Outputs {
            result: bytes,
            ..Outputs::default()
        }
    }

    /// With `text` as the stage's part of `summary.txt`.
    pub fn with_text(mut self, text: String) -> Self {
        self.text = text;
        self
    }

    /// Add a file under the output folder.
    pub fn file(&mut self, relative: impl Into<String>, bytes: Vec<u8>) {
        self.files.push((relative.into(), bytes));
    }

    /// Add a pretty-printed JSON file.
    pub fn json_file<T: Serialize + ?Sized>(&mut self, relative: impl Into<String>, value: &T) {
        self.file(
            relative,
            serde_json::to_vec_pretty(value).expect("stage results serialise"),
        );
    }

    /// The objects of the run record.
    pub(crate) fn into_objects(self) -> BTreeMap<String, Vec<u8>> {
        let mut m = BTreeMap::new();
        m.insert(RESULT.to_owned(), self.result);
        m.insert(TEXT.to_owned(), self.text.into_bytes());
        for (rel, bytes) in self.files {
            m.insert(format!("{FILES}{rel}"), bytes);
        }
        m
    }
}

/// The output files among a stage's objects: (relative path, bytes).
pub(crate) fn object_files(
    objects: &BTreeMap<String, Vec<u8>>,
) -> impl Iterator<Item = (&str, &[u8])> {
    objects
        .iter()
        .filter_map(|(name, b)| Some((name.strip_prefix(FILES)?, b.as_slice())))
}

/// The output files a run record names: (relative path, object hash).
pub(crate) fn record_files(record: &RunRecord) -> impl Iterator<Item = (&str, &str)> {
    record
        .outputs
        .iter()
        .filter_map(|(name, o)| Some((name.strip_prefix(FILES)?, o.hash.as_str())))
}

/// A cached result that no longer reads as the type this driftlab expects.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum ResultError {
    #[error(transparent)]
    Cache(#[from] CacheError),
    #[error("the result of stage `{stage}` has not been computed")]
    Absent { stage: String },
    #[error(
        "the cached result of stage `{stage}` cannot be read: {message}; re-run with `--force {stage}`"
    )]
    Unreadable { stage: String, message: String },
}

#[derive(Default)]
struct Slot {
    record: Option<RunRecord>,
    bytes: BTreeMap<String, Arc<Vec<u8>>>,
}

/// The outputs of every stage of a run, by plan index.
pub struct Results<'a> {
    store: &'a Store,
    ids: Vec<String>,
    slots: Vec<Mutex<Slot>>,
}

impl<'a> Results<'a> {
    /// No results yet for the stages `ids` (plan order).
    pub fn new(store: &'a Store, ids: Vec<String>) -> Self {
        let slots = ids.iter().map(|_| Mutex::new(Slot::default())).collect();
        Results { store, ids, slots }
    }

    fn slot(&self, i: usize) -> std::sync::MutexGuard<'_, Slot> {
        self.slots[i].lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Stage `i` was found in the cache.
    pub fn cached(&self, i: usize, record: RunRecord) {
        self.slot(i).record = Some(record);
    }

    /// Stage `i` just ran: its record and the bytes it produced (kept in memory).
    pub fn ran(&self, i: usize, record: RunRecord, objects: BTreeMap<String, Vec<u8>>) {
        let mut s = self.slot(i);
        s.record = Some(record);
        s.bytes = objects
            .into_iter()
            .filter(|(name, _)| !name.starts_with(FILES))
            .map(|(k, v)| (k, Arc::new(v)))
            .collect();
    }

    /// The run record of stage `i`, when it ran or was found cached.
    pub fn record(&self, i: usize) -> Option<RunRecord> {
        self.slot(i).record.clone()
    }

    fn bytes(&self, i: usize, name: &str) -> Result<Arc<Vec<u8>>, ResultError> {
        let mut s = self.slot(i);
        if let Some(b) = s.bytes.get(name) {
            return Ok(b.clone());
        }
        let absent = || ResultError::Absent {
            stage: self.ids[i].clone(),
        };
        let hash = s
            .record
            .as_ref()
            .ok_or_else(absent)?
            .outputs
            .get(name)
            .ok_or_else(absent)?
            .hash
            .clone();
        let b = Arc::new(self.store.read_object(&hash)?);
        s.bytes.insert(name.to_owned(), b.clone());
        Ok(b)
    }

    /// The typed result of stage `i`.
    pub fn result<T: DeserializeOwned>(&self, i: usize) -> Result<T, ResultError> {
        let bytes = self.bytes(i, RESULT)?;
        ciborium::from_reader(bytes.as_slice()).map_err(|e| ResultError::Unreadable {
            stage: self.ids[i].clone(),
            message: e.to_string(),
        })
    }

    /// The text of stage `i`.
    pub fn text(&self, i: usize) -> Result<String, ResultError> {
        let bytes = self.bytes(i, TEXT)?;
        String::from_utf8(bytes.to_vec()).map_err(|e| ResultError::Unreadable {
            stage: self.ids[i].clone(),
            message: e.to_string(),
        })
    }
}

/// Values shared by the stages of one run without being cached (an ingested log read by
/// the ingest, characterise and navigate stages; a simulated drive read by each of its
/// filter variants). Nothing is locked while a value is computed: a stage may be waiting in
/// rayon's scheduler and run another stage on the same thread, so waiting for a value in
/// progress could deadlock. Two stages asking at the same moment may both compute it; the
/// first stored copy is kept (values are deterministic). Failures are not remembered.
pub struct Memo<V> {
    values: Mutex<HashMap<String, Arc<V>>>,
}

impl<V> Default for Memo<V> {
    fn default() -> Self {
        Memo {
            values: Mutex::new(HashMap::new()),
        }
    }
}

impl<V> Memo<V> {
    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<String, Arc<V>>> {
        self.values.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The value of `key`, computed by `f` if it is not known yet.
    pub fn get_or_try<E>(&self, key: &str, f: impl FnOnce() -> Result<V, E>) -> Result<Arc<V>, E> {
        if let Some(v) = self.lock().get(key) {
            return Ok(v.clone());
        }
        let v = Arc::new(f()?);
        Ok(self.lock().entry(key.to_owned()).or_insert(v).clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cache::{LockOptions, StageKey};

    #[test]
    fn results_read_back_from_the_store_equal_what_ran() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path(), &LockOptions::exclusive(), |_| {}).unwrap();
        let value = vec![
            0.1_f64,
            1.0 / 3.0,
            6.02214076e23,
            f64::INFINITY,
            -0.0,
            f64::NAN,
        ];
        let mut out = Outputs::new(&value).with_text("text\n".into());
        out.file("u/a.csv", b"x,y\n".to_vec());
        let key = StageKey::new("k", 1, &(), BTreeMap::new()).unwrap();
        let objects = out.into_objects();
        let record = store.put(&key, &objects, 0.1).unwrap();
        assert_eq!(
            record_files(&record).map(|(r, _)| r).collect::<Vec<_>>(),
            ["u/a.csv"]
        );
        let fresh = Results::new(&store, vec!["k".into()]);
        fresh.ran(0, record.clone(), objects);
        let cached = Results::new(&store, vec!["k".into()]);
        cached.cached(0, store.get(key.hex()).unwrap().unwrap());
        for r in [&fresh, &cached] {
            let back = r.result::<Vec<f64>>(0).unwrap();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&back), bits(&value));
            assert_eq!(r.text(0).unwrap(), "text\n");
        }
        let none = Results::new(&store, vec!["z".into()]);
        assert!(matches!(
            none.result::<Vec<f64>>(0),
            Err(ResultError::Absent { .. })
        ));
        assert!(matches!(
            cached.result::<String>(0),
            Err(ResultError::Unreadable { .. })
        ));
    }

    #[test]
    fn a_memo_computes_once_and_forgets_failures() {
        let memo: Memo<u32> = Memo::default();
        let mut calls = 0;
        let e: Result<Arc<u32>, &str> = memo.get_or_try("a", || {
            calls += 1;
            Err("no")
        });
        assert!(e.is_err());
        for _ in 0..3 {
            let v = memo
                .get_or_try::<()>("a", || {
                    calls += 1;
                    Ok(7)
                })
                .unwrap();
            assert_eq!(*v, 7);
        }
        assert_eq!(calls, 2);
    }
}
