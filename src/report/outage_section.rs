//! The navigation section of the report: per drive, the paper's Table 6 (maximum horizontal
//! error per outage and per filter variant, with their RMS, mean, maximum and % of distance)
//! and the drift of each variant against time since the outage start.

use crate::report::figures::figure;
use crate::report::model::{Block, Cell, Column, Section, Table};
use crate::report::navigation::SUMMARY_STATS;
use crate::report::plots::{Plot, PlotAxis, PlotError, Series, Stroke};
use crate::run::{DriveSummary, VariantSummary};

/// The section of every drive.
pub fn section(drives: &[DriveSummary]) -> Result<Section, PlotError> {
    let mut blocks = Vec::new();
    for d in drives {
        blocks.push(Block::Heading {
            text: format!("Drive `{}` ({})", d.drive, d.source),
        });
        for v in &d.variants {
            blocks.push(Block::Note {
                text: format!("`{}`: {} states, {}.", v.name, v.states, v.origin),
            });
        }
        blocks.push(Block::Table(table6(d)));
        blocks.push(Block::Figure(drift_figure(d)?));
    }
    Ok(Section {
        id: "navigation".into(),
        title: "Navigation through GNSS outages".into(),
        blocks,
    })
}

/// Table 6: one row per outage, then RMS, mean and max of the maxima and % of distance.
fn table6(d: &DriveSummary) -> Table {
    let mut columns = vec![
        Column::text("outage"),
        Column::num("start", "s"),
        Column::num("length", "s"),
        Column::num("distance", "m"),
    ];
    columns.extend(d.variants.iter().map(|v| Column::num(&v.name, "m")));
    let mut t = Table::new(
        format!("{}-outages", d.drive),
        format!(
            "Maximum horizontal position error during each GNSS outage of drive `{}`, per filter variant (the paper's Table 6); then the RMS, mean and maximum of those maxima and their sum as a share of the distance travelled [%].",
            d.drive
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

/// Mean horizontal error over the outages against time since their start, per variant.
fn drift_figure(d: &DriveSummary) -> Result<crate::report::model::Figure, PlotError> {
    let mut plot = Plot::new(
        format!("drift {}", d.drive),
        PlotAxis {
            label: "time since outage start [s]".into(),
            log: false,
        },
        PlotAxis {
            label: "horizontal error [m]".into(),
            log: false,
        },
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
        format!("{}-drift", d.drive),
        format!(
            "Horizontal position error against time since the start of the GNSS outages of drive `{}`: mean (solid) and maximum (dashed) over the outages, per filter variant.",
            d.drive
        ),
        &plot,
    )
}
