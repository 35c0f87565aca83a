//! The plan of a pipeline: its stage instances (one per kind, unit and filter variant), the
//! parameters each depends on, the files it reads and the stages whose results it reads.
//! Pure: built from the validated pipeline without reading any data.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::{Value, json};

use crate::config::Pipeline;
use crate::config::pipeline::{DriveSource, FilterErrors, ImuSource, NavigationSpec, UnitSpec};
use crate::report::provenance::input_files;

/// What a stage instance does, in execution order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// Estimate a unit's deterministic errors from its calibration run.
    Calibrate,
    /// Read (or simulate) and check one source of a unit.
    Ingest,
    /// ACF, Allan variance, wavelet variances and the contamination test of a static log.
    Characterise,
    /// GMWM over the model set and WIC ranking of one unit.
    Select,
    /// Models at given parameters against one unit's wavelet variance.
    Evaluate,
    /// The multi-replicate GMWM fit of `[models] joint`.
    Joint,
    /// The comparison of the units' selected models.
    Compare,
    /// One filter variant on one drive, evaluated over the outages.
    Navigate,
    /// The HTML/PDF report and its tables.
    Report,
}

impl Kind {
    /// Every kind, in execution order.
    pub const ALL: [Kind; 9] = [
        Kind::Calibrate,
        Kind::Ingest,
        Kind::Characterise,
        Kind::Select,
        Kind::Evaluate,
        Kind::Joint,
        Kind::Compare,
        Kind::Navigate,
        Kind::Report,
    ];

    /// The name used in stage ids, the lock file and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Calibrate => "calibrate",
            Kind::Ingest => "ingest",
            Kind::Characterise => "characterise",
            Kind::Select => "select",
            Kind::Evaluate => "evaluate",
            Kind::Joint => "joint",
            Kind::Compare => "compare",
            Kind::Navigate => "navigate",
            Kind::Report => "report",
        }
    }

    /// The algorithm version of the stage's code: bumping it invalidates cached results.
    pub fn version(self) -> u32 {
        use crate::stages;
        match self {
            Kind::Calibrate => stages::calibrate::VERSION,
            Kind::Ingest => stages::ingest::VERSION,
            Kind::Characterise => stages::characterise::VERSION,
            Kind::Select | Kind::Joint => stages::select::VERSION,
            Kind::Evaluate => stages::evaluate::VERSION,
            Kind::Compare => crate::report::across_units::VERSION,
            Kind::Navigate => stages::navigate::VERSION,
            Kind::Report => crate::report::build::VERSION,
        }
    }
}

/// Which source of a unit an ingest stage reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    Static,
    Dynamic,
    Gnss,
    Reference,
}

impl Role {
    /// `static`, `dynamic`, `gnss` or `reference`.
    pub fn name(self) -> &'static str {
        match self {
            Role::Static => "static",
            Role::Dynamic => "dynamic",
            Role::Gnss => "gnss",
            Role::Reference => "reference",
        }
    }
}

/// What a stage instance is about.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Subject {
    /// The whole pipeline (joint, compare, report).
    Pipeline,
    /// One unit (calibrate, characterise, select, evaluate).
    Unit(String),
    /// One source of a unit (ingest).
    Source(String, Role),
    /// One filter variant on the drive of a unit (navigate).
    Variant { drive: String, filter: String },
}

/// One stage instance of the plan.
#[derive(Clone, Debug)]
pub struct Stage {
    /// `kind` or `kind/unit[/role|/filter]`, e.g. `select/imu1`, `navigate/car/extended`.
    pub id: String,
    pub kind: Kind,
    pub subject: Subject,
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
pub struct Plan {
    pub stages: Vec<Stage>,
}

impl Plan {
    /// Plan every stage of `p`.
    pub fn new(p: &Pipeline) -> Plan {
        let mut b = Builder {
            p,
            stages: Vec::new(),
        };
        for u in &p.units {
            b.unit(u);
        }
        b.across_units();
        if let Some(nav) = &p.navigation {
            b.navigation(nav);
        }
        if p.report.is_some() {
            let deps = (0..b.stages.len()).collect();
            let params = json!({
                "name": p.name,
                "title": p.title,
                "report": p.report,
                "pipeline_blake3": p.source_blake3,
                "overrides": p.overrides,
            });
            let files = p
                .report
                .as_ref()
                .and_then(|r| r.templates.as_deref())
                .map(template_files)
                .unwrap_or_default();
            b.push(Kind::Report, Subject::Pipeline, deps, params, files);
        }
        Plan { stages: b.stages }
    }

    /// The index of stage `id`.
    pub fn index(&self, id: &str) -> Option<usize> {
        self.stages.iter().position(|s| s.id == id)
    }

    /// The stages matching `pattern`: an id, a kind (`select`), or a `*` wildcard over ids
    /// (`navigate/*/extended`).
    pub fn matching(&self, pattern: &str) -> Vec<usize> {
        self.stages
            .iter()
            .enumerate()
            .filter(|(_, s)| {
                s.id == pattern
                    || s.kind.name() == pattern
                    || crate::config::wildcard_match(pattern, &s.id)
            })
            .map(|(i, _)| i)
            .collect()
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

/// Every file of a template folder, sorted (a missing folder was refused by `check`).
fn template_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.is_file())
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    files
}

struct Builder<'a> {
    p: &'a Pipeline,
    stages: Vec<Stage>,
}

impl Builder<'_> {
    fn push(
        &mut self,
        kind: Kind,
        subject: Subject,
        deps: Vec<usize>,
        params: Value,
        files: Vec<PathBuf>,
    ) -> usize {
        let id = match &subject {
            Subject::Pipeline => kind.name().to_owned(),
            Subject::Unit(u) => format!("{}/{u}", kind.name()),
            Subject::Source(u, r) => format!("{}/{u}/{}", kind.name(), r.name()),
            Subject::Variant { drive, filter } => format!("{}/{drive}/{filter}", kind.name()),
        };
        self.stages.push(Stage {
            id,
            kind,
            subject,
            deps,
            params: relative_paths(params, self.p),
            files,
        });
        self.stages.len() - 1
    }

    fn find(&self, id: &str) -> Option<usize> {
        self.stages.iter().position(|s| s.id == id)
    }

    fn unit(&mut self, u: &UnitSpec) {
        let calibrate = u.calibration.as_ref().map(|c| {
            let files = unit_files(self.p, &u.id, "calibration");
            self.push(
                Kind::Calibrate,
                Subject::Unit(u.id.clone()),
                Vec::new(),
                json!({ "calibration": c }),
                files,
            )
        });
        let mut static_ingest = None;
        for (role, source) in [(Role::Static, &u.static_log), (Role::Dynamic, &u.dynamic)] {
            let Some(source) = source else { continue };
            let simulated_errors =
                matches!(source, ImuSource::Simulated(_)) && u.simulated_calibration().is_some();
            let applied = simulated_errors || u.calibrates(role == Role::Static);
            let deps = if applied {
                calibrate.into_iter().collect()
            } else {
                Vec::new()
            };
            let i = self.push(
                Kind::Ingest,
                Subject::Source(u.id.clone(), role),
                deps,
                json!({ "source": source, "calibrated": applied }),
                unit_files(self.p, &u.id, role.name()),
            );
            if role == Role::Static {
                static_ingest = Some(i);
            }
        }
        for (role, source) in [(Role::Gnss, &u.gnss), (Role::Reference, &u.reference)] {
            if let Some(spec) = source {
                self.push(
                    Kind::Ingest,
                    Subject::Source(u.id.clone(), role),
                    Vec::new(),
                    json!({ "source": spec }),
                    unit_files(self.p, &u.id, role.name()),
                );
            }
        }
        let characterise = static_ingest.map(|i| {
            self.push(
                Kind::Characterise,
                Subject::Unit(u.id.clone()),
                vec![i],
                json!({ "analysis": self.p.analysis }),
                Vec::new(),
            )
        });
        let Some(models) = &self.p.models else { return };
        // The GMWM's input: the characterised static log, or a given wavelet-variance table.
        let (deps, files, wv) = match (characterise, &u.wv) {
            (Some(c), _) => (vec![c], Vec::new(), Value::Null),
            (None, Some(spec)) => (Vec::new(), vec![spec.path.clone()], json!(spec)),
            (None, None) => return,
        };
        let selection = json!({ "set": models.set, "options": models.options, "wv": wv });
        self.push(
            Kind::Select,
            Subject::Unit(u.id.clone()),
            deps.clone(),
            selection.clone(),
            files.clone(),
        );
        if !models.evaluate.is_empty() {
            let mut params = selection;
            params["evaluate"] = json!(models.evaluate);
            self.push(
                Kind::Evaluate,
                Subject::Unit(u.id.clone()),
                deps,
                params,
                files,
            );
        }
    }

    fn across_units(&mut self) {
        let Some(models) = &self.p.models else { return };
        let mut joint = None;
        let inputs: Vec<usize> = models
            .joint
            .iter()
            .filter_map(|u| self.find(&format!("select/{u}")))
            .collect();
        if inputs.len() >= 2 {
            // The joint fit reads what the units' selections read.
            let deps: Vec<usize> = inputs
                .iter()
                .flat_map(|&i| self.stages[i].deps.clone())
                .collect();
            let files: Vec<PathBuf> = inputs
                .iter()
                .flat_map(|&i| self.stages[i].files.clone())
                .collect();
            let wv: serde_json::Map<String, Value> = inputs
                .iter()
                .filter(|&&i| !self.stages[i].params["wv"].is_null())
                .map(|&i| {
                    (
                        self.stages[i].id.clone(),
                        self.stages[i].params["wv"].clone(),
                    )
                })
                .collect();
            joint = Some(self.push(
                Kind::Joint,
                Subject::Pipeline,
                deps,
                json!({ "set": models.set, "options": models.options,
                        "joint": models.joint, "wv": wv }),
                files,
            ));
        }
        let selections: Vec<usize> = (0..self.stages.len())
            .filter(|&i| self.stages[i].kind == Kind::Select)
            .collect();
        if selections.len() >= 2 || joint.is_some() {
            let mut deps = selections;
            deps.extend(joint);
            self.push(
                Kind::Compare,
                Subject::Pipeline,
                deps,
                json!({ "set": models.set.name, "joint": models.joint }),
                Vec::new(),
            );
        }
    }

    fn navigation(&mut self, nav: &NavigationSpec) {
        for d in &nav.drives {
            let unit = self.p.units.iter().find(|u| u.id == d.unit);
            let mut drive_deps = Vec::new();
            let mut drive_params = json!({
                "drive": d.unit,
                "nav": unit.map(|u| &u.nav),
                "outages": nav.outages,
                "convergence_s": nav.convergence_s,
            });
            match &d.source {
                DriveSource::Recorded => {
                    for role in [Role::Dynamic, Role::Gnss, Role::Reference] {
                        drive_deps.extend(self.find(&format!("ingest/{}/{}", d.unit, role.name())));
                    }
                }
                DriveSource::SimulatedRecordedNoise { noise_unit } => {
                    drive_deps.extend(self.find(&format!("ingest/{noise_unit}/static")));
                    drive_params["trajectory"] = json!(nav.simulated);
                    drive_params["noise_from"] = json!(noise_unit);
                }
                DriveSource::SimulatedModelNoise => {
                    drive_params["trajectory"] = json!(nav.simulated);
                    drive_params["noise_models"] = json!(unit.and_then(|u| u.static_log.as_ref()));
                }
            }
            for f in &nav.filters {
                let from = f.models_from.as_deref().unwrap_or(&d.unit);
                let mut deps = drive_deps.clone();
                let mut params = drive_params.clone();
                params["filter"] = json!(f);
                match &f.errors {
                    FilterErrors::Acf(_) => {
                        deps.extend(self.find(&format!("characterise/{from}")));
                        deps.extend(self.find(&format!("ingest/{from}/static")));
                    }
                    FilterErrors::Selected => deps.extend(self.find(&format!("select/{from}"))),
                    FilterErrors::Simulated => {
                        let spec = self.p.units.iter().find(|u| u.id == from);
                        params["models"] = json!(spec.and_then(|u| u.static_log.as_ref()));
                    }
                    FilterErrors::Explicit(_) => {}
                }
                deps.sort_unstable();
                deps.dedup();
                self.push(
                    Kind::Navigate,
                    Subject::Variant {
                        drive: d.unit.clone(),
                        filter: f.name.clone(),
                    },
                    deps,
                    params,
                    Vec::new(),
                );
            }
        }
    }
}

/// The files of unit `unit` in role `role` (`static`, …, `calibration`).
fn unit_files(p: &Pipeline, unit: &str, role: &str) -> Vec<PathBuf> {
    input_files(p)
        .into_iter()
        .filter(|(u, r, _)| u == unit && *r == role)
        .map(|(_, _, path)| path)
        .collect()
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

    fn plan(text: &str) -> Plan {
        let p = config::parse(text, "t.toml", Path::new("/tmp"), &LoadOptions::default())
            .expect("valid pipeline");
        Plan::new(&p)
    }

    fn ids(plan: &Plan) -> Vec<&str> {
        plan.stages.iter().map(|s| s.id.as_str()).collect()
    }

    #[test]
    fn the_demo_plans_every_kind_with_dependencies_first() {
        let p = plan(config::EMBEDDED_DEMO);
        for (i, s) in p.stages.iter().enumerate() {
            assert!(s.deps.iter().all(|&d| d < i), "{} depends forward", s.id);
        }
        let kinds: std::collections::BTreeSet<Kind> = p.stages.iter().map(|s| s.kind).collect();
        for k in [
            Kind::Calibrate,
            Kind::Ingest,
            Kind::Characterise,
            Kind::Select,
            Kind::Navigate,
            Kind::Report,
        ] {
            assert!(kinds.contains(&k), "no {k:?} stage in {:?}", ids(&p));
        }
        let report = p.index("report").unwrap();
        assert_eq!(report, p.stages.len() - 1);
        assert_eq!(p.stages[report].deps.len(), p.stages.len() - 1);
        // A `selected` filter reads its unit's selection, an `acf` one the characterisation.
        let navigate: Vec<&Stage> = p
            .stages
            .iter()
            .filter(|s| s.kind == Kind::Navigate)
            .collect();
        assert!(navigate.len() >= 2);
        for s in navigate {
            let reads = |k: Kind| s.deps.iter().any(|&d| p.stages[d].kind == k);
            let errors = &s.params["filter"]["errors"];
            if errors == "Selected" {
                assert!(reads(Kind::Select), "{}", s.id);
            } else if errors.get("Acf").is_some() {
                assert!(reads(Kind::Characterise), "{}", s.id);
            }
        }
    }

    #[test]
    fn patterns_depth_and_ancestry() {
        let text = r#"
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
        let p = plan(text);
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
        let keep = p.with_ancestors(&[2]);
        assert_eq!(keep, [true, true, true, false, false, false, false]);
        assert_eq!(p.dependents(3), [4, 5, 6]);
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
