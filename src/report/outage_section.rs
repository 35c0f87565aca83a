//! The navigation section of the report: per drive, the paper's Table 6 (maximum horizontal
//! error per outage and per filter variant, with their RMS, mean, maximum and % of distance),
//! the reference trajectory with the outages highlighted, the horizontal error of each
//! variant against time with the outages shaded (the paper's Fig. 15) and the drift of each
//! variant against time since the outage start.

use std::ops::Range;

use crate::report::figures::figure;
use crate::report::model::{Block, Cell, Column, Figure, Section, Table};
use crate::report::plots::{Plot, PlotAxis, PlotError, Series, Stroke};
use crate::report::study_section;
use crate::report::variants_table::variants_tables;
use crate::stages::navigate::{DriveSummary, SUMMARY_STATS, VariantSummary};
use crate::stages::study::StudySummary;

/// Palette index of the reference track (black) and of its outage stretches (orange).
const REFERENCE_COLOUR: usize = 6;
const OUTAGE_COLOUR: usize = 5;

/// The section of every drive, with its Monte-Carlo study when there is one.
pub fn section(drives: &[DriveSummary], studies: &[StudySummary]) -> Result<Section, PlotError> {
    let mut blocks = Vec::new();
    for d in drives {
        blocks.push(Block::Heading {
            text: format!("{} ({})", d.title(), d.source),
        });
        for v in &d.variants {
            blocks.push(Block::Note {
                text: format!("`{}`: {} states, {}.", v.name, v.states, v.origin),
            });
        }
        // The study runs on the primary outage set.
        let study = studies
            .iter()
            .find(|s| s.drive == d.drive && d.set.as_ref().is_none_or(|s| s.primary));
        blocks.push(Block::Table(table6(d, study.map(|s| s.realisations))));
        blocks.extend(variants_tables(d).into_iter().map(Block::Table));
        if let Some(s) = study {
            blocks.extend(study_section::blocks(s)?);
        }
        if !d.track.time_s.is_empty() {
            blocks.push(Block::Figure(trajectory_figure(d)?));
        }
        if d.variants.iter().any(|v| !v.error.time_s.is_empty()) {
            blocks.push(Block::Figure(error_figure(d)?));
        }
        blocks.push(Block::Figure(drift_figure(d)?));
    }
    Ok(Section {
        id: "navigation".into(),
        title: "Navigation through GNSS outages".into(),
        blocks,
    })
}

/// Table 6: one row per outage, then RMS, mean and max of the maxima and % of distance. A
/// simulated drive's table is one realisation (the drive's seed); `study` is the number of
/// realisations of its study, if it has one.
fn table6(d: &DriveSummary, study: Option<usize>) -> Table {
    let mut columns = vec![
        Column::text("outage"),
        Column::num("start", "s"),
        Column::num("length", "s"),
        Column::num("distance", "m"),
    ];
    columns.extend(d.variants.iter().map(|v| Column::num(&v.name, "m")));
    let realisation = match study {
        _ if !d.source.starts_with("simulated") => String::new(),
        Some(n) => format!(
            " This is one realisation of the simulated drive (its seed); the study below repeats it {n} times."
        ),
        None => " This is one realisation of the simulated drive (its seed): one draw of the IMU errors and GNSS noise, not a comparison of the variants (`[study]` repeats it)."
            .to_owned(),
    };
    let mut t = Table::new(
        format!("{}-outages", d.key()),
        format!(
            "Maximum horizontal position error during each GNSS outage of {}, per filter variant (the paper's Table 6); then the RMS, mean and maximum of those maxima and their sum as a share of the distance travelled [%].{realisation}",
            d.label()
        ),
        columns,
    );
    let t0 = d.start.time_s;
    for (i, w) in d.windows.iter().enumerate() {
        let of = |v: &VariantSummary| v.outages.iter().find(|o| o.index == i).cloned();
        let distance = d.variants.first().and_then(of).map(|o| o.distance_m);
        let mut row = vec![
            Cell::int(i + 1),
            Cell::num(w.start_s - t0),
            Cell::num(w.length_s()),
            Cell::opt(distance),
        ];
        row.extend(
            d.variants
                .iter()
                .map(|v| Cell::opt(of(v).map(|o| o.max_horizontal_m))),
        );
        t.push(row);
    }
    let mut summary = |name: &str, cells: Vec<Cell>| {
        let mut row = vec![
            Cell::text(name),
            Cell::opt(None),
            Cell::opt(None),
            Cell::opt(None),
        ];
        row.extend(cells);
        t.push(row);
    };
    for (name, get) in SUMMARY_STATS {
        summary(
            name,
            d.variants
                .iter()
                .map(|v| Cell::num(get(&v.summary.max_horizontal)))
                .collect(),
        );
    }
    summary(
        "% of distance",
        d.variants
            .iter()
            .map(|v| Cell::num(v.summary.relative_horizontal_percent))
            .collect(),
    );
    t
}

/// The runs of consecutive points inside one outage: (outage, index range).
fn outage_runs(outage: &[Option<usize>]) -> Vec<(usize, Range<usize>)> {
    let mut runs: Vec<(usize, Range<usize>)> = Vec::new();
    for (i, o) in outage.iter().enumerate() {
        let Some(k) = *o else { continue };
        match runs.last_mut() {
            Some((last, r)) if *last == k && r.end == i => r.end = i + 1,
            _ => runs.push((k, i..i + 1)),
        }
    }
    runs
}

/// A linear axis.
fn linear(label: &str) -> PlotAxis {
    PlotAxis {
        label: label.into(),
        log: false,
    }
}

/// The reference's track, north against east (equal scales), each outage's stretch thick
/// (from the point before it, so it starts at the outage start) and each variant's solution
/// during the outages dashed.
fn trajectory_figure(d: &DriveSummary) -> Result<Figure, PlotError> {
    let mut plot = Plot::new(
        format!("trajectory {}", d.key()),
        linear("east of the start [m]"),
        linear("north of the start [m]"),
    );
    plot.equal_scale = true;
    let t = &d.track;
    plot.series.push(Series::new(
        "reference",
        &t.east_m,
        &t.north_m,
        REFERENCE_COLOUR,
        Stroke::Solid,
    ));
    for (n, (_, r)) in outage_runs(&t.outage).into_iter().enumerate() {
        let r = r.start.saturating_sub(1)..r.end;
        plot.series.push(Series::new(
            if n == 0 { "reference in outages" } else { "" },
            &t.east_m[r.clone()],
            &t.north_m[r],
            OUTAGE_COLOUR,
            Stroke::Thick,
        ));
    }
    for (k, v) in d.variants.iter().enumerate() {
        let s = &v.outage_track;
        for (n, (_, r)) in outage_runs(&s.outage).into_iter().enumerate() {
            plot.series.push(Series::new(
                if n == 0 { v.name.as_str() } else { "" },
                &s.east_m[r.clone()],
                &s.north_m[r],
                k,
                Stroke::Dashed,
            ));
        }
    }
    figure(
        format!("{}-trajectory", d.key()),
        format!(
            "{}: reference trajectory, north against east in metres from its first epoch after the filter start (black), with the stretches of its {} GNSS outages highlighted (thick orange) and each filter variant's solution during them (dashed).",
            d.title(),
            d.windows.len()
        ),
        &plot,
    )
}

/// Horizontal error of every variant against time since the filter start, outages shaded.
fn error_figure(d: &DriveSummary) -> Result<Figure, PlotError> {
    let t0 = d.start.time_s;
    let mut plot = Plot::new(
        format!("horizontal error {}", d.key()),
        linear("time since the filter start [s]"),
        linear("horizontal error [m]"),
    );
    plot.spans = d
        .windows
        .iter()
        .map(|w| (w.start_s - t0, w.end_s - t0))
        .collect();
    for (k, v) in d.variants.iter().enumerate() {
        let time: Vec<f64> = v.error.time_s.iter().map(|t| t - t0).collect();
        plot.series.push(Series::new(
            v.name.as_str(),
            &time,
            &v.error.horizontal_m,
            k,
            Stroke::Solid,
        ));
    }
    figure(
        format!("{}-horizontal-error", d.key()),
        format!(
            "{}: horizontal position error of each filter variant against time since the filter start, GNSS outages shaded (cf. the paper's Fig. 15).",
            d.title()
        ),
        &plot,
    )
}

/// Mean horizontal error over the outages against time since their start, per variant.
fn drift_figure(d: &DriveSummary) -> Result<Figure, PlotError> {
    let mut plot = Plot::new(
        format!("drift {}", d.key()),
        linear("time since outage start [s]"),
        linear("horizontal error [m]"),
    );
    for (k, v) in d.variants.iter().enumerate() {
        plot.series.push(Series::new(
            format!("{} (mean)", v.name),
            &v.curve.time_s,
            &v.curve.mean_m,
            k,
            Stroke::Solid,
        ));
        plot.series.push(Series::new(
            format!("{} (max)", v.name),
            &v.curve.time_s,
            &v.curve.max_m,
            k,
            Stroke::Dashed,
        ));
    }
    figure(
        format!("{}-drift", d.key()),
        format!(
            "Horizontal position error against time since the start of the GNSS outages of {}: mean (solid) and maximum (dashed) over the outages, per filter variant.",
            d.label()
        ),
        &plot,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outage_runs_split_at_every_change_of_window() {
        let o = [
            None,
            Some(0),
            Some(0),
            None,
            Some(1),
            Some(1),
            Some(2),
            None,
        ];
        assert_eq!(outage_runs(&o), vec![(0, 1..3), (1, 4..6), (2, 6..7)]);
        assert!(outage_runs(&[None, None]).is_empty());
    }
}
