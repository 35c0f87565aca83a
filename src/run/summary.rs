//! The run summary assembled from every stage's results: `summary.json`, `summary.txt`,
//! `navigation.json` and each drive's `navigation.csv` (cheap, so never cached).

use super::navigation::drives;
use super::{Ctx, ImuSourceSummary, RunError, RunSummary, UnitSummary, text};
use crate::engine::plan::Kind;
use crate::io::position::PositionReport;
use crate::report::navigation::comparison_table;

/// The summary of a run whose every stage has a result.
pub fn summary(ctx: &Ctx<'_>) -> Result<RunSummary, RunError> {
    let p = ctx.p;
    let mut units = Vec::with_capacity(p.units.len());
    for u in &p.units {
        let mut imu = Vec::new();
        for role in ["static", "dynamic"] {
            let Some(mut s) = ctx.maybe::<ImuSourceSummary>(&format!("ingest/{}/{role}", u.id))?
            else {
                continue;
            };
            if role == "static" {
                s.characterisation_text = ctx.text(&format!("characterise/{}", u.id))?;
            }
            imu.push(s);
        }
        let mut positions = Vec::new();
        for role in ["gnss", "reference"] {
            if let Some(r) = ctx.maybe::<PositionReport>(&format!("ingest/{}/{role}", u.id))? {
                positions.push((role.to_owned(), r));
            }
        }
        let selection_text = match ctx.text(&format!("select/{}", u.id))? {
            Some(mut t) => {
                t.push_str(&ctx.text(&format!("evaluate/{}", u.id))?.unwrap_or_default());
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
            calibration_text: ctx.text(&format!("calibrate/{}", u.id))?,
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
        text: String::new(),
    };
    let across = ctx.text("compare")?.unwrap_or_default();
    summary.text = text::render(&summary, p, &across);
    Ok(summary)
}

/// The files of the summary: relative path → bytes.
pub fn summary_files(s: &RunSummary) -> Vec<(String, Vec<u8>)> {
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
                format!("{}/navigation/navigation.csv", d.drive),
                comparison_table(d).to_text().into_bytes(),
            ));
        }
    }
    files
}
