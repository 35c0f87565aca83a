//! The Monte-Carlo study's part of a drive's navigation section: Table 6 over N realisations
//! (mean [5th, 95th percentile] of the maximum horizontal error per outage and variant, and
//! of its RMS over the outages), the paired comparison of the variants with its interval,
//! the position and attitude ANEES of each variant with its χ² band, and a strip plot of the realisations'
//! maxima per outage.

use crate::report::figures::figure;
use crate::report::model::{Block, Cell, Column, Figure, Table};
use crate::report::plots::{Plot, PlotAxis, PlotError, Series, Stroke};
use crate::stages::study::StudySummary;

/// Horizontal spread of the variants' strips around an outage's number (in outage units).
const STRIP_WIDTH: f64 = 0.5;

/// The blocks of one study.
pub fn blocks(s: &StudySummary) -> Result<Vec<Block>, PlotError> {
    let mut blocks = vec![Block::Table(table(s))];
    for p in s.pairs.iter().filter(|p| p.outage == "all") {
        blocks.push(Block::Note {
            text: s.pair_sentence(p),
        });
    }
    for c in &s.consistency {
        blocks.push(Block::Note {
            text: s.consistency_sentence(c),
        });
    }
    blocks.push(Block::Figure(strip_figure(s)?));
    Ok(blocks)
}

/// Table 6 over the realisations: one row per outage and one for the RMS over the outages;
/// per variant the mean, 5th and 95th percentile.
fn table(s: &StudySummary) -> Table {
    let mut columns = vec![
        Column::text("outage"),
        Column::num("start", "s"),
        Column::num("length", "s"),
    ];
    for v in &s.variants {
        columns.push(Column::num(&format!("{v} mean"), "m"));
        columns.push(Column::num(&format!("{v} p05"), "m"));
        columns.push(Column::num(&format!("{v} p95"), "m"));
    }
    let jitter = if s.outage_jitter_s > 0.0 {
        format!(
            "; each outage's start moved by a uniform draw in ±{} s per realisation (start and length of the first realisation shown)",
            s.outage_jitter_s
        )
    } else {
        String::new()
    };
    let mut t = Table::new(
        format!("{}-study", s.drive),
        format!(
            "Maximum horizontal position error during each GNSS outage of drive `{}` over {} realisations (seeds {}…{}: new IMU error paths and GNSS noise on the same trajectory{}): mean, 5th and 95th percentile per filter variant; the last row is the same of the RMS over the outages of each realisation.",
            s.drive, s.realisations, s.seeds[0], s.seeds[1], jitter
        ),
        columns,
    );
    let mut labels: Vec<&str> = Vec::new();
    for g in &s.groups {
        if !labels.contains(&g.outage.as_str()) {
            labels.push(&g.outage);
        }
    }
    for label in labels {
        let window = label
            .parse::<usize>()
            .ok()
            .and_then(|o| s.windows_s.get(o - 1));
        let mut row = vec![
            Cell::text(if label == "rms" { "RMS" } else { label }),
            Cell::opt(window.map(|w| w[0])),
            Cell::opt(window.map(|w| w[1] - w[0])),
        ];
        for v in &s.variants {
            let g = s
                .groups
                .iter()
                .find(|g| g.outage == label && &g.variant == v);
            let m = g.map(|g| &g.summary);
            row.push(Cell::opt(m.map(|m| m.mean)));
            row.push(Cell::opt(m.map(|m| m.p05)));
            row.push(Cell::opt(m.map(|m| m.p95)));
        }
        t.push(row);
    }
    t
}

/// One point per realisation, outage (x: its number, the variants side by side) and variant
/// (y: its maximum horizontal error); each variant's mean as a dashed tick.
fn strip_figure(s: &StudySummary) -> Result<Figure, PlotError> {
    let mut plot = Plot::new(
        format!("study {}", s.drive),
        PlotAxis {
            label: "outage".into(),
            log: false,
        },
        PlotAxis {
            label: "maximum horizontal error [m]".into(),
            log: false,
        },
    );
    let variants = s.variants.len().max(1) as f64;
    for (k, v) in s.variants.iter().enumerate() {
        let offset = STRIP_WIDTH * ((k as f64 + 0.5) / variants - 0.5);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        let mut mean_ticks = Vec::new();
        for g in s.groups.iter().filter(|g| &g.variant == v) {
            let Ok(o) = g.outage.parse::<usize>() else {
                continue;
            };
            let centre = o as f64 + offset;
            x.extend(std::iter::repeat_n(centre, g.values.len()));
            y.extend(&g.values);
            mean_ticks.push((centre, g.summary.mean));
        }
        plot.series
            .push(Series::new(v.as_str(), &x, &y, k, Stroke::Markers));
        let half = 0.4 * STRIP_WIDTH / variants;
        for (n, (c, m)) in mean_ticks.into_iter().enumerate() {
            plot.series.push(Series::new(
                if n == 0 {
                    format!("{v} mean")
                } else {
                    String::new()
                },
                &[c - half, c + half],
                &[m, m],
                k,
                Stroke::Thick,
            ));
        }
    }
    figure(
        format!("{}-study-strips", s.drive),
        format!(
            "Drive `{}`: maximum horizontal error of each of the {} realisations per GNSS outage (markers; the filter variants side by side) and its mean over the realisations (bar).",
            s.drive, s.realisations
        ),
        &plot,
    )
}
