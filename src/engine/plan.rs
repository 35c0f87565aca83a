//! The plan of a pipeline: its stage instances, the parameters each depends on, the files it
//! reads and the stages whose results it reads, in an order where every dependency comes
//! first. Generic over the stage id; a [`Planner`] is how a catalogue builds it. Pure: built
//! from the validated pipeline without reading any data.

use std::path::{Path, PathBuf};

use serde_json::Value;

use super::Id;
use crate::config::Pipeline;

/// One stage instance of the plan.
#[derive(Clone, Debug)]
pub struct Stage<I> {
    /// Which stage this is, e.g. `select/imu1`, `navigate/car/extended`.
    pub id: I,
    /// The name of its kind (`select`), matched by a kind pattern and part of its key.
    pub kind: &'static str,
    /// The algorithm version of its kind: bumping it invalidates cached results.
    pub version: u32,
    /// Indices (into [`Plan::stages`], all smaller than this stage's) of the stages whose
    /// results it reads.
    pub deps: Vec<usize>,
    /// The resolved parameters the stage's result depends on; paths under the pipeline's
    /// data folder or its own folder are written relative to them (`$data/…`,
    /// `$pipeline/…`) so moving a checkout does not invalidate the cache.
    pub params: Value,
    /// Files the stage reads, hashed by content into its key.
    pub files: Vec<PathBuf>,
}

/// The stage instances of a pipeline in a topological order (every dependency first).
#[derive(Clone, Debug)]
pub struct Plan<I> {
    pub stages: Vec<Stage<I>>,
}

impl<I: Id> Plan<I> {
    /// The index of stage `id`.
    pub fn index(&self, id: &I) -> Option<usize> {
        self.stages.iter().position(|s| s.id == *id)
    }

    /// The stages matching `pattern`: an id, a kind (`select`), or a `*` wildcard over ids
    /// (`navigate/*/extended`).
    pub fn matching(&self, pattern: &str) -> Vec<usize> {
        self.stages
            .iter()
            .enumerate()
            .filter(|(_, s)| {
                let id = s.id.to_string();
                id == pattern || s.kind == pattern || crate::config::wildcard_match(pattern, &id)
            })
            .map(|(i, _)| i)
            .collect()
    }

    /// Every stage id, comma-separated (for messages naming the stages of a pipeline).
    pub fn id_list(&self) -> String {
        let ids: Vec<String> = self.stages.iter().map(|s| s.id.to_string()).collect();
        ids.join(", ")
    }

    /// `targets` and every stage they depend on, transitively, as a mask over the stages.
    pub fn with_ancestors(&self, targets: &[usize]) -> Vec<bool> {
        let mut keep = vec![false; self.stages.len()];
        let mut stack = targets.to_vec();
        while let Some(i) = stack.pop() {
            if !keep[i] {
                keep[i] = true;
                stack.extend(&self.stages[i].deps);
            }
        }
        keep
    }

    /// The stages downstream of `i` (not including it), transitively.
    pub fn dependents(&self, i: usize) -> Vec<usize> {
        let mut hit = vec![false; self.stages.len()];
        hit[i] = true;
        let mut out = Vec::new();
        for (j, s) in self.stages.iter().enumerate().skip(i + 1) {
            if s.deps.iter().any(|&d| hit[d]) {
                hit[j] = true;
                out.push(j);
            }
        }
        out
    }

    /// The depth of every stage: 0 without dependencies, else one more than its deepest
    /// dependency. Stages of one depth never depend on each other.
    pub fn depths(&self) -> Vec<usize> {
        let mut depth = vec![0; self.stages.len()];
        for (i, s) in self.stages.iter().enumerate() {
            depth[i] = s.deps.iter().map(|&d| depth[d] + 1).max().unwrap_or(0);
        }
        depth
    }
}

/// Builds a [`Plan`]: stage kinds add their instances in execution order, naming the
/// stages they read by id.
pub struct Planner<'a, I> {
    /// The pipeline being planned.
    pub p: &'a Pipeline,
    plan: Plan<I>,
}

impl<'a, I: Id> Planner<'a, I> {
    /// An empty plan of `p`.
    pub fn new(p: &'a Pipeline) -> Self {
        Planner {
            p,
            plan: Plan { stages: Vec::new() },
        }
    }

    /// Add stage `id` of kind `kind` (version `version`) reading the planned stages among
    /// `reads` (ids not planned are left out: an optional input) and `files`; returns its
    /// index.
    pub fn push(
        &mut self,
        id: I,
        (kind, version): (&'static str, u32),
        reads: &[I],
        params: Value,
        files: Vec<PathBuf>,
    ) -> usize {
        let mut deps: Vec<usize> = reads.iter().filter_map(|r| self.index(r)).collect();
        deps.sort_unstable();
        deps.dedup();
        let params = relative_paths(params, self.p);
        self.plan.stages.push(Stage {
            id,
            kind,
            version,
            deps,
            params,
            files,
        });
        self.plan.stages.len() - 1
    }

    /// The index of stage `id`, if planned.
    pub fn index(&self, id: &I) -> Option<usize> {
        self.plan.index(id)
    }

    /// The stages planned so far.
    pub fn stages(&self) -> &[Stage<I>] {
        &self.plan.stages
    }

    /// The finished plan.
    pub fn finish(self) -> Plan<I> {
        self.plan
    }
}

/// `v` with every string that is a path under the data folder or the pipeline's folder
/// rewritten as `$data/…` or `$pipeline/…`, and every `null` inside an array (an unset
/// optional element, e.g. `scale_factor = [none, {…}]`) written as `"none"`, which the lock
/// file can hold.
fn relative_paths(v: Value, p: &Pipeline) -> Value {
    match v {
        Value::String(s) => Value::String(relative(&s, &p.data_dir, &p.base_dir)),
        Value::Array(a) => Value::Array(
            a.into_iter()
                .map(|x| match x {
                    Value::Null => Value::String("none".into()),
                    x => relative_paths(x, p),
                })
                .collect(),
        ),
        Value::Object(o) => Value::Object(
            o.into_iter()
                .map(|(k, x)| (k, relative_paths(x, p)))
                .collect(),
        ),
        other => other,
    }
}

/// `path` as stage parameters and key inputs name it: relative to the data or pipeline folder.
pub(crate) fn display_path(path: &Path, p: &Pipeline) -> String {
    relative(&path.to_string_lossy(), &p.data_dir, &p.base_dir)
}

fn relative(s: &str, data: &Path, base: &Path) -> String {
    // Component-wise, so `./a.csv` under `.` and `dir/a.csv` under `dir` (a run from
    // another folder) both become `$…/a.csv`; a string that is no path (`3GM+WN`) never
    // starts with the root's components.
    let path = Path::new(s);
    for (root, name) in [(data, "$data"), (base, "$pipeline")] {
        if let Ok(rest) = path.strip_prefix(root)
            && !root.as_os_str().is_empty()
        {
            return format!("{name}/{}", rest.display());
        }
    }
    s.to_owned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{self, LoadOptions};

    /// A plan of string ids: `ab` reads `a` and `b`, `c` reads `ab`, `d` stands alone.
    fn toy() -> Plan<String> {
        let p = config::parse(
            config::EMBEDDED_DEMO,
            "t.toml",
            Path::new("/tmp"),
            &LoadOptions::default(),
        )
        .expect("the demo is valid");
        let mut b = Planner::new(&p);
        let kind = ("toy", 1);
        for (id, reads) in [
            ("a", vec![]),
            ("b", vec![]),
            ("ab", vec!["a", "b", "zz"]),
            ("c", vec!["ab"]),
            ("d/x", vec![]),
        ] {
            let reads: Vec<String> = reads.into_iter().map(str::to_owned).collect();
            b.push(id.to_owned(), kind, &reads, Value::Null, Vec::new());
        }
        b.finish()
    }

    #[test]
    fn patterns_depth_and_ancestry() {
        let p = toy();
        assert_eq!(p.stages[2].deps, [0, 1], "an unplanned read is left out");
        assert_eq!(p.matching("toy"), [0, 1, 2, 3, 4]);
        assert_eq!(p.matching("d/*"), [4]);
        assert_eq!(p.matching("ab"), [2]);
        assert!(p.matching("e").is_empty());
        assert_eq!(p.depths(), [0, 0, 1, 2, 0]);
        assert_eq!(p.with_ancestors(&[3]), [true, true, true, true, false]);
        assert_eq!(p.dependents(0), [2, 3]);
        assert_eq!(p.id_list(), "a, b, ab, c, d/x");
    }

    #[test]
    fn paths_under_the_data_and_pipeline_folders_are_relative() {
        let data = Path::new("/data/sets");
        let base = Path::new("/home/u/pipelines");
        assert_eq!(
            relative("/data/sets/static/imu1.csv.gz", data, base),
            "$data/static/imu1.csv.gz"
        );
        assert_eq!(relative("/home/u/pipelines/t", data, base), "$pipeline/t");
        assert_eq!(relative("/elsewhere/x", data, base), "/elsewhere/x");
        assert_eq!(relative("3GM+WN", data, base), "3GM+WN");
        let here = Path::new(".");
        assert_eq!(relative("./a.csv", here, here), "$data/a.csv");
        assert_eq!(relative("d/a.csv", Path::new("d"), here), "$data/a.csv");
        assert_eq!(relative("WN", here, here), "WN");
    }
}
