//! The run summary assembled from every stage's results: `summary.json`, `summary.txt`,
//! `navigation.json` and each drive's `navigation.csv` (cheap, so never cached).

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use super::ingest::ImuSourceSummary;
use super::navigate::{DriveSummary, comparison_table, drives};
use super::study::{StudySummary, studies};
use super::{Ctx, Kind, Role, StageError, StageId};
use crate::config::Pipeline;
use crate::io::position::PositionReport;

/// One unit's sources.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct UnitSummary {
    pub id: String,
    /// Whether a calibration was estimated and which logs it corrected.
    pub calibrated: Vec<String>,
    #[serde(skip)]
    pub calibration_text: Option<String>,
    /// Text of the model selection (and of models at given parameters), if any.
    #[serde(skip)]
    pub selection_text: Option<String>,
    pub imu: Vec<ImuSourceSummary>,
    /// GNSS and reference logs, with their role.
    pub positions: Vec<(String, PositionReport)>,
}

/// The result of a run.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    pub pipeline: String,
    pub title: String,
    /// The `--set` overrides applied.
    pub overrides: Vec<String>,
    pub tool_version: &'static str,
    pub ingest_stage_version: u32,
    pub characterise_stage_version: u32,
    pub calibrate_stage_version: u32,
    pub select_stage_version: u32,
    pub evaluate_stage_version: u32,
    pub navigate_stage_version: u32,
    pub units: Vec<UnitSummary>,
    /// Every drive with every filter variant, when the pipeline navigates.
    pub navigation: Option<Vec<DriveSummary>>,
    /// The Monte-Carlo navigation study of each simulated drive (`[study]`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub studies: Vec<StudySummary>,
    /// Human-readable rendering (also written as `summary.txt`).
    #[serde(skip)]
    pub text: String,
}

/// The summary of a run whose every stage has a result.
pub(super) fn summary(ctx: &Ctx<'_>) -> Result<RunSummary, StageError> {
    let p = ctx.p;
    let mut units = Vec::with_capacity(p.units.len());
    for u in &p.units {
        let mut imu = Vec::new();
        let unit = || u.id.clone();
        for role in [Role::Static, Role::Dynamic] {
            let Some(mut s) = ctx.maybe::<ImuSourceSummary>(&super::ingest_id(&u.id, role))? else {
                continue;
            };
            if role == Role::Static {
                s.characterisation_text = ctx.text(&StageId::Characterise { unit: unit() })?;
            }
            imu.push(s);
        }
        let mut positions = Vec::new();
        for role in [Role::Gnss, Role::Reference] {
            if let Some(r) = ctx.maybe::<PositionReport>(&super::ingest_id(&u.id, role))? {
                positions.push((role.name().to_owned(), r));
            }
        }
        let selection_text = match ctx.text(&StageId::Select { unit: unit() })? {
            Some(mut t) => {
                let evaluation = ctx.text(&StageId::Evaluate { unit: unit() })?;
                t.push_str(&evaluation.unwrap_or_default());
                Some(t)
            }
            None => None,
        };
        units.push(UnitSummary {
            id: u.id.clone(),
            calibrated: imu
                .iter()
                .filter(|s| s.calibrated)
                .map(|s| s.role.clone())
                .collect(),
            calibration_text: ctx.text(&StageId::Calibrate { unit: unit() })?,
            selection_text,
            imu,
            positions,
        });
    }
    let navigation = match p.navigation {
        Some(_) => Some(drives(ctx)?),
        None => None,
    };
    let mut summary = RunSummary {
        pipeline: p.name.clone(),
        title: p.title.clone(),
        overrides: p.overrides.clone(),
        tool_version: env!("CARGO_PKG_VERSION"),
        ingest_stage_version: Kind::Ingest.version(),
        characterise_stage_version: Kind::Characterise.version(),
        calibrate_stage_version: Kind::Calibrate.version(),
        select_stage_version: Kind::Select.version(),
        evaluate_stage_version: Kind::Evaluate.version(),
        navigate_stage_version: Kind::Navigate.version(),
        units,
        navigation,
        studies: studies(ctx)?,
        text: String::new(),
    };
    let across = ctx.text(&StageId::Compare {})?.unwrap_or_default();
    summary.text = render(&summary, p, &across);
    Ok(summary)
}

/// The files of the summary: relative path → bytes.
pub(super) fn files(s: &RunSummary) -> crate::engine::Named {
    let mut files = vec![
        (
            "summary.json".to_owned(),
            serde_json::to_vec_pretty(s).expect("the summary serialises"),
        ),
        ("summary.txt".to_owned(), s.text.clone().into_bytes()),
    ];
    if let Some(drives) = &s.navigation {
        files.push((
            "navigation.json".to_owned(),
            serde_json::to_vec_pretty(drives).expect("navigation serialises"),
        ));
        for d in drives {
            files.push((
                format!("{}/navigation.csv", d.dir()),
                comparison_table(d).to_text().into_bytes(),
            ));
        }
    }
    files
}

/// The text summary: one block per unit, numbers with their units.
fn render(s: &RunSummary, p: &Pipeline, across_units: &str) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "{} — {}", s.pipeline, s.title);
    for u in &s.units {
        let _ = writeln!(t, "\nunit {}", u.id);
        if let Some(c) = &u.calibration_text {
            t.push_str(c);
            let _ = writeln!(
                t,
                "    applied to: {}",
                if u.calibrated.is_empty() {
                    "no log".to_owned()
                } else {
                    u.calibrated.join(", ")
                }
            );
        }
        for src in &u.imu {
            let _ = writeln!(
                t,
                "  {} log: {} samples at {:.3} Hz, {:.1} s — {}",
                src.role, src.samples, src.rate_hz, src.duration_s, src.origin
            );
            if let Some(c) = &src.checks {
                let _ = writeln!(
                    t,
                    "    checks: {} rows read, {} repeated rows ({} dropped), {} non-finite rows dropped, {} gaps > 1.5 intervals (longest interval {:.4} s)",
                    c.rows_read,
                    c.duplicate_rows,
                    c.duplicates_dropped,
                    c.nonfinite_rows_dropped,
                    c.gaps,
                    c.max_interval_s
                );
                if let Some(o) = &c.first_out_of_range {
                    let _ = writeln!(
                        t,
                        "    out of range: {} samples beyond their sensor's plausible range, {}; the first on line {} (column `{}`): {:e} {} against ±{} {}",
                        c.out_of_range_samples,
                        if c.out_of_range_rows_dropped > 0 {
                            format!("{} rows dropped", c.out_of_range_rows_dropped)
                        } else {
                            "kept (flagged)".to_owned()
                        },
                        o.line,
                        o.column,
                        o.value_si,
                        o.unit,
                        o.range_si,
                        o.unit,
                    );
                }
            }
            for ch in &src.channels {
                let _ = writeln!(
                    t,
                    "    {:<8} mean {:>+13.6e} {:<7} std {:>12.6e} {:<7} (mean {:+.6e} {}, std {:.6e} {})",
                    ch.channel,
                    ch.mean,
                    ch.unit,
                    ch.std,
                    ch.unit,
                    ch.mean_si,
                    ch.si_unit,
                    ch.std_si,
                    ch.si_unit
                );
            }
            if let Some(text) = &src.characterisation_text {
                t.push_str(text);
            }
        }
        if let Some(text) = &u.selection_text {
            t.push_str(text);
        }
        for (role, r) in &u.positions {
            let q: Vec<String> = r
                .by_quality
                .iter()
                .map(|(q, n)| format!("Q{q}: {n}"))
                .collect();
            let _ = writeln!(
                t,
                "  {role} log: {} epochs kept of {} ({}), {:.1} s — {}",
                r.epochs_kept,
                r.epochs_read,
                if q.is_empty() {
                    "no quality column".to_owned()
                } else {
                    q.join(", ")
                },
                r.duration_s,
                r.path.display()
            );
        }
    }
    t.push_str(across_units);
    for d in s.navigation.iter().flatten() {
        t.push_str(&d.text);
    }
    for study in &s.studies {
        t.push_str(&super::study::text(study));
    }
    let _ = writeln!(t, "\nwritten: {}", p.output.join("summary.json").display());
    t
}
