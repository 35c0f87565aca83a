//! The variants of one drive and outage set side by side: their land-vehicle constraints and
//! updates, the RMS and mean of the per-outage maximum horizontal errors — beside those of the
//! same variant without constraints when the pipeline has it — and the consistency of their
//! covariance in the outages (share of epochs inside 3σ horizontally, mean NEES per outage
//! against its band); and for each variant whose noise scale the consistency tuning chose,
//! the tuning's grid.

use crate::nav::tuning::verdict;
use crate::report::model::{Cell, Column, Table};
use crate::stages::navigate::{DriveSummary, Tuning, VariantSummary};

/// The tables of `d`: the variants, then (once per drive: with its primary outage set) the
/// grid of each tuned variant.
pub fn variants_tables(d: &DriveSummary) -> Vec<Table> {
    let mut out = vec![variants_table(d)];
    if d.set.as_ref().is_none_or(|s| s.primary) {
        out.extend(
            d.variants
                .iter()
                .filter_map(|v| v.tuning.as_ref().map(|t| tuning_table(d, &v.name, t))),
        );
    }
    out
}

/// The grid of the consistency tuning of variant `name`: per noise scale and tuning set the
/// share inside 3σ, the mean NEES per outage and the RMS of the maxima, and the verdict.
fn tuning_table(d: &DriveSummary, name: &str, t: &Tuning) -> Table {
    let mut columns = vec![Column::num("noise scale", "-")];
    for set in &t.sets {
        columns.push(Column::num(&format!("{set}: inside 3σ"), "%"));
        columns.push(Column::num(&format!("{set}: mean NEES"), "-"));
        columns.push(Column::num(&format!("{set}: RMS of maxima"), "m"));
    }
    columns.push(Column::text("verdict"));
    let mut table = Table::new(
        format!("{}-tuning-{name}", d.drive),
        format!(
            "Consistency tuning of `{name}` on drive `{}`: the factor on the σ of its sensor states' driving noise against the share of outage epochs inside 3σ horizontally, the mean NEES per outage and the RMS of the per-outage maximum horizontal errors on the outage sets {}; chosen: the smallest factor with at least {:.0} % inside 3σ and a mean NEES not above its band on every set (marked ✓).",
            d.drive,
            t.sets.join(", "),
            100.0 * t.share
        ),
        columns,
    );
    for (i, p) in t.points.iter().enumerate() {
        let mut row = vec![Cell::num(p.noise_scale)];
        for (rms, c) in &p.schemes {
            row.push(Cell::num(100.0 * c.share_horizontal_within_3sigma));
            row.push(Cell::num(c.mean_group_nees));
            row.push(Cell::num(*rms));
        }
        let mark = if t.chosen == Some(i) { " ✓" } else { "" };
        row.push(Cell::text(format!(
            "{}{mark}",
            format!("{:?}", verdict(p, t.share)).to_lowercase()
        )));
        table.push(row);
    }
    table
}

/// The variants of `d` side by side (see the module docs).
fn variants_table(d: &DriveSummary) -> Table {
    let columns = vec![
        Column::text("variant"),
        Column::text("states"),
        Column::num("noise scale", "-"),
        Column::text("constraints"),
        Column::text("NHC / ZUPT / ZARU updates"),
        Column::num("RMS of maxima", "m"),
        Column::num("mean of maxima", "m"),
        Column::text("without constraints"),
        Column::num("its RMS", "m"),
        Column::num("RMS ratio", "-"),
        Column::num("inside 3σ horizontally", "%"),
        Column::num("mean NEES per outage", "-"),
        Column::text("NEES band (95 %)"),
    ];
    let mut t = Table::new(
        format!("{}-variants", d.key()),
        format!(
            "Filter variants on {}: the factor on the σ of their sensor states' driving noise; land-vehicle constraints and their update counts; RMS and mean over the outages of the maximum horizontal error, beside the same variant without the constraints (and the ratio with/without); share of the outage epochs whose north and east errors lie inside ±3σ, and the mean over the outages of each outage's mean position NEES with its 95 % band for that many outages (χ²₃ₙ quantiles / n).",
            d.label()
        ),
        columns,
    );
    let by_name = |n: &str| d.variants.iter().find(|v| v.name == n);
    for v in &d.variants {
        let twin: Option<&VariantSummary> = v.unconstrained.as_deref().and_then(by_name);
        let rms = v.summary.max_horizontal.rms;
        let c = v.consistency_outages;
        let u = v.constraint_updates;
        t.push(vec![
            Cell::text(&v.name),
            Cell::int(v.states),
            Cell::num(v.noise_scale),
            Cell::text(v.constraints.label()),
            Cell::text(format!("{} / {} / {}", u.nhc, u.zupt, u.zaru)),
            Cell::num(rms),
            Cell::num(v.summary.max_horizontal.mean),
            Cell::text(twin.map_or("—".to_owned(), |w| w.name.clone())),
            Cell::opt(twin.map(|w| w.summary.max_horizontal.rms)),
            Cell::opt(twin.map(|w| rms / w.summary.max_horizontal.rms)),
            Cell::opt(c.map(|c| 100.0 * c.share_horizontal_within_3sigma)),
            Cell::opt(c.map(|c| c.mean_group_nees)),
            Cell::text(c.map_or("—".to_owned(), |c| {
                format!(
                    "[{:.2}, {:.2}]{}",
                    c.mean_nees_band[0],
                    c.mean_nees_band[1],
                    if c.mean_nees_in_band() {
                        ""
                    } else {
                        " (outside)"
                    }
                )
            })),
        ]);
    }
    t
}
