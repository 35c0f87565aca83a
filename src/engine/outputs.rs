//! What stages produce and how later stages read it: [`Outputs`] (a typed result as CBOR,
//! named data objects such as an ingested log, a text and files under the output folder),
//! [`Results`] (every stage's outputs during a run, read from the cache on demand) and
//! [`Ctx`], the view of them a stage body gets.
//!
//! Later stages always read an upstream result from its CBOR bytes, whether it was just
//! computed or read from the cache, so a run gives the same numbers however much of it was
//! cached.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use serde::Serialize;
use serde::de::DeserializeOwned;

use super::Id;
use super::plan::{Plan, Stage};
use super::progress::Progress;
use crate::cache::{CacheError, FileHasher, RunRecord, Store};
use crate::config::Pipeline;

/// Object names of a stage's run record: `result`, `text`, `data/<name>` and
/// `files/<relative path>`.
const RESULT: &str = "result";
const TEXT: &str = "text";
const DATA: &str = "data/";
const FILES: &str = "files/";

/// What one stage instance produced.
/// Named byte strings: (name or path relative to the output folder with `/`, bytes).
pub type Named = Vec<(String, Vec<u8>)>;

#[derive(Debug, Default)]
pub struct Outputs {
    /// The typed result, as CBOR (which keeps every f64 bit for bit, NaN and infinities
    /// included), that later stages and the summary read.
    pub result: Vec<u8>,
    /// Its part of `summary.txt`.
    pub text: String,
    /// Named values later stages read besides the result (e.g. an ingested log), as CBOR.
    pub data: Named,
    /// Files under the output folder: relative path (with `/`) → bytes.
    pub files: Named,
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

    /// Add the named value `value` (CBOR), which later stages read with [`Ctx::data`].
    pub fn data<T: Serialize + ?Sized>(&mut self, name: &str, value: &T) {
        let mut bytes = Vec::new();
        ciborium::into_writer(value, &mut bytes).expect("stage data serialise");
        self.data.push((name.to_owned(), bytes));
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
        for (name, bytes) in self.data {
            m.insert(format!("{DATA}{name}"), bytes);
        }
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
    #[error("stage `{stage}` is not in the plan")]
    NotPlanned { stage: String },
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

    /// The object `name` of stage `i`, decoded from CBOR.
    fn decode<T: DeserializeOwned>(&self, i: usize, name: &str) -> Result<T, ResultError> {
        let bytes = self.bytes(i, name)?;
        ciborium::from_reader(bytes.as_slice()).map_err(|e| ResultError::Unreadable {
            stage: self.ids[i].clone(),
            message: e.to_string(),
        })
    }

    /// The typed result of stage `i`.
    pub fn result<T: DeserializeOwned>(&self, i: usize) -> Result<T, ResultError> {
        self.decode(i, RESULT)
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

/// An output file that could not be written.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("cannot write `{path}`: {source}")]
pub struct OutputError {
    pub path: PathBuf,
    #[source]
    pub source: std::io::Error,
}

/// What a stage body sees: the pipeline, the plan, and the results of every stage so far
/// (those it depends on are complete).
pub struct Ctx<'a, I> {
    pub p: &'a Pipeline,
    plan: &'a Plan<I>,
    results: &'a Results<'a>,
    /// The run's file hasher (memoised: input files the keys hashed are not read again).
    pub hasher: &'a FileHasher,
    /// The run's progress display (none in a cluster job).
    progress: Option<&'a Progress>,
}

impl<'a, I: Id> Ctx<'a, I> {
    /// A view of `results` of the stages of `plan`.
    pub(crate) fn new(
        p: &'a Pipeline,
        plan: &'a Plan<I>,
        results: &'a Results<'a>,
        hasher: &'a FileHasher,
    ) -> Self {
        Ctx {
            p,
            plan,
            results,
            hasher,
            progress: None,
        }
    }

    /// The same view, reporting the stages' progress to `progress`.
    pub(crate) fn with_progress(self, progress: &'a Progress) -> Self {
        Ctx {
            progress: Some(progress),
            ..self
        }
    }

    /// Stage `id` has done `done` of `total` units of `what` (shown on its progress line).
    pub fn step(&self, id: &I, what: &str, done: usize, total: usize) {
        if let Some(p) = self.progress {
            p.step(&id.to_string(), what, done, total);
        }
    }

    fn index(&self, id: &I) -> Result<usize, ResultError> {
        self.plan.index(id).ok_or_else(|| ResultError::NotPlanned {
            stage: id.to_string(),
        })
    }

    /// The plan being run.
    pub(crate) fn plan(&self) -> &'a Plan<I> {
        self.plan
    }

    /// Whether stage `id` is in the plan.
    pub fn planned(&self, id: &I) -> bool {
        self.plan.index(id).is_some()
    }

    /// The result of stage `id`.
    pub fn result<T: DeserializeOwned>(&self, id: &I) -> Result<T, ResultError> {
        self.results.result(self.index(id)?)
    }

    /// The result of stage `id`, `None` when the plan has no such stage.
    pub fn maybe<T: DeserializeOwned>(&self, id: &I) -> Result<Option<T>, ResultError> {
        match self.plan.index(id) {
            Some(i) => Ok(Some(self.results.result(i)?)),
            None => Ok(None),
        }
    }

    /// The named data object `name` of stage `id` (see [`Outputs::data`]).
    pub fn data<T: DeserializeOwned>(&self, id: &I, name: &str) -> Result<T, ResultError> {
        self.results
            .decode(self.index(id)?, &format!("{DATA}{name}"))
    }

    /// The text of stage `id`, `None` when the plan has no such stage.
    pub fn text(&self, id: &I) -> Result<Option<String>, ResultError> {
        match self.plan.index(id) {
            Some(i) => Ok(Some(self.results.text(i)?)),
            None => Ok(None),
        }
    }

    /// Every stage of the plan, in plan order.
    pub fn stages(&self) -> &'a [Stage<I>] {
        &self.plan.stages
    }

    /// The run record of stage `i` of [`Ctx::stages`], when it ran or was found cached.
    pub fn record(&self, i: usize) -> Option<RunRecord> {
        self.results.record(i)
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
}
