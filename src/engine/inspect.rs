//! Looking at a pipeline's stages without running them: `status` (fresh, stale or missing,
//! with one reason each), `explain` (a stage's key document and what changed since the lock
//! file), `dag` (the stages and what each reads, as text or Graphviz) and `gc`.

use std::fmt::Write as _;

use super::execute::resolve;
use super::keys::keys;
use super::plan::Plan;
use super::{Catalogue, EngineError, Locations, lock_reason, open_store};
use crate::cache::{GcReport, LockMode, PipelineLock, StageKey, Store};
use crate::config::Pipeline;

/// The state of one stage.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum State {
    /// The cache holds a result for the current key.
    Fresh,
    /// The lock file has an older key for it: something changed.
    Stale,
    /// Never run, or its outputs are gone from the cache.
    Missing,
}

/// One line of `driftlab status`.
#[derive(Clone, Debug)]
pub struct StageStatus {
    pub id: String,
    pub state: State,
    /// Why it is stale or missing (empty when fresh).
    pub reason: String,
}

/// The plan, its keys and the lock file, with the cache opened for reading.
struct Inspection<I> {
    plan: Plan<I>,
    ids: Vec<String>,
    keys: Vec<StageKey>,
    lock: Option<PipelineLock>,
    store: Store,
}

fn inspect<C: Catalogue>(p: &Pipeline, at: &Locations) -> Result<Inspection<C::Id>, EngineError> {
    let plan = C::plan(p);
    let ids = plan.stages.iter().map(|s| s.id.to_string()).collect();
    let store = open_store(&at.cache, LockMode::Shared)?;
    let keys = keys(&plan, p, &store.file_hasher()?)?;
    let lock = PipelineLock::read(&at.lock)?;
    Ok(Inspection {
        plan,
        ids,
        keys,
        lock,
        store,
    })
}

/// Every stage's state, in plan order.
///
/// # Errors
/// The cache, the lock file or an input file cannot be read.
pub fn status<C: Catalogue>(p: &Pipeline, at: &Locations) -> Result<Vec<StageStatus>, EngineError> {
    let x = inspect::<C>(p, at)?;
    let jobs = super::cluster::job_states(at, &x.ids, &x.keys, &super::slurm::Slurm::new());
    let mut out = Vec::with_capacity(x.plan.stages.len());
    for (id, key) in x.ids.iter().zip(&x.keys) {
        let fresh = x.store.get(key.hex())?.is_some();
        let state = if fresh {
            State::Fresh
        } else if x
            .lock
            .as_ref()
            .and_then(|l| l.stages.get(id))
            .is_some_and(|e| e.key != key.hex())
        {
            State::Stale
        } else {
            State::Missing
        };
        let reason = if fresh {
            String::new()
        } else {
            lock_reason(x.lock.as_ref(), id, key)
        };
        let reason = match jobs.get(id) {
            Some((job, state)) if !fresh => format!("job {job} {state}; {reason}"),
            _ => reason,
        };
        out.push(StageStatus {
            id: id.clone(),
            state,
            reason,
        });
    }
    Ok(out)
}

/// The text of `driftlab status`.
pub fn status_text(rows: &[StageStatus]) -> String {
    let mut t = String::new();
    for r in rows {
        let state = match r.state {
            State::Fresh => "fresh",
            State::Stale => "stale",
            State::Missing => "missing",
        };
        let line = format!("{state:<8} {:<40} {}", r.id, r.reason);
        let _ = writeln!(t, "{}", line.trim_end());
    }
    let n = |s: State| rows.iter().filter(|r| r.state == s).count();
    let _ = writeln!(
        t,
        "{} fresh, {} stale, {} missing",
        n(State::Fresh),
        n(State::Stale),
        n(State::Missing)
    );
    t
}

/// The text of `driftlab explain STAGE`: the stage's key, its parameters, its inputs with
/// their hashes, and every change since the lock file's entry.
///
/// # Errors
/// The pattern matches no stage, or the cache, the lock file or an input cannot be read.
pub fn explain<C: Catalogue>(
    p: &Pipeline,
    at: &Locations,
    pattern: &str,
) -> Result<String, EngineError> {
    let x = inspect::<C>(p, at)?;
    let hits = resolve(&x.plan, &[pattern.to_owned()])?;
    let mut t = String::new();
    for i in hits {
        let (id, key) = (&x.ids[i], &x.keys[i]);
        let doc = key.doc();
        let fresh = x.store.get(key.hex())?.is_some();
        let _ = writeln!(t, "stage {id} ({} version {})", doc.kind, doc.version);
        let _ = writeln!(t, "  key     {}", key.hex());
        let state = if fresh {
            "fresh (in the cache)".to_owned()
        } else {
            lock_reason(x.lock.as_ref(), id, key)
        };
        let _ = writeln!(t, "  status  {state}");
        let _ = writeln!(t, "  inputs");
        for (name, hash) in &doc.inputs {
            let _ = writeln!(t, "    {name:<50} {}", &hash[..12]);
        }
        if doc.inputs.is_empty() {
            let _ = writeln!(t, "    none");
        }
        let params = serde_json::to_string_pretty(&doc.params).expect("params serialise");
        let _ = writeln!(t, "  parameters");
        for line in params.lines() {
            let _ = writeln!(t, "    {line}");
        }
        match x.lock.as_ref().and_then(|l| l.stages.get(id)) {
            None => {
                let _ = writeln!(t, "  since the lock file: not in it (never run)");
            }
            Some(e) => {
                let changes = e.key_doc().diff(doc);
                if changes.is_empty() {
                    let _ = writeln!(t, "  since the lock file: unchanged");
                } else {
                    let _ = writeln!(t, "  since the lock file:");
                    for c in changes {
                        let _ = writeln!(t, "    {c}");
                    }
                }
            }
        }
    }
    Ok(t)
}

/// The text of `driftlab dag`: each stage with the stages it reads; with `dot`, a
/// Graphviz digraph (`driftlab dag p.toml --dot | dot -Tsvg > dag.svg`).
pub fn dag<C: Catalogue>(p: &Pipeline, dot: bool) -> String {
    let plan = C::plan(p);
    let mut t = String::new();
    if dot {
        let _ = writeln!(t, "digraph driftlab {{\n  rankdir=LR;\n  node [shape=box];");
        for s in &plan.stages {
            let _ = writeln!(t, "  \"{}\";", s.id);
            for &d in &s.deps {
                let _ = writeln!(t, "  \"{}\" -> \"{}\";", plan.stages[d].id, s.id);
            }
        }
        let _ = writeln!(t, "}}");
        return t;
    }
    let depths = plan.depths();
    for (s, depth) in plan.stages.iter().zip(depths) {
        let reads: Vec<String> = s
            .deps
            .iter()
            .map(|&d| plan.stages[d].id.to_string())
            .collect();
        let files = s.files.len();
        let _ = write!(t, "{:indent$}{}", "", s.id, indent = 2 * depth);
        if !reads.is_empty() {
            let _ = write!(t, "  ← {}", reads.join(", "));
        }
        if files > 0 {
            let _ = write!(
                t,
                "  ({files} input file{})",
                if files == 1 { "" } else { "s" }
            );
        }
        let _ = writeln!(t);
    }
    t
}

/// `driftlab gc`: remove from the cache every object and run record the lock files of
/// `locks` do not name, and leftover temporary files.
///
/// # Errors
/// The cache cannot be locked or cleaned.
pub fn gc(cache: &std::path::Path, locks: &[PipelineLock]) -> Result<GcReport, EngineError> {
    let store = open_store(cache, LockMode::Exclusive)?;
    let keep = locks.iter().flat_map(|l| l.referenced_objects()).collect();
    Ok(store.gc(&keep)?)
}
