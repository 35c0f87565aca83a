//! The Monte-Carlo navigation study `study/<drive>` (`[study]`): every filter variant on N
//! realisations of a simulated drive — the same trajectory, new IMU error paths and GNSS
//! noise per realisation (seed `seed + r`), or with recorded noise N disjoint segments of
//! the recording; optionally the outage starts jittered — so that the paper's Table 6 can be
//! stated with its spread and the variants compared on the same realisations.
//!
//! Per outage and variant: mean, median, 5th and 95th percentile of the maximum horizontal
//! error over the realisations, and the same of its RMS over the outages ("rms"); per pair of
//! variants the ratio of the means with its bootstrap interval and the share of realisations
//! the first wins ([`crate::stochastic::summary_stats`]); per variant the ANEES of the
//! position and of the attitude error at the outage epochs with its χ² band. Realisations run in parallel;
//! the result does not depend on the thread count.
//!
//! Writes `<drive>/navigation/study.csv`, `paired.csv`, `consistency.csv` and
//! `realisations.csv`.

use std::fmt::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};

use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::drive::{self, DriveData, DriveError};
use super::navigate::{FilterInput, VariantModel, filter_variant, initialisation};
use super::{Ctx, Planner, Role, Scope, StageError, StageId};
use crate::config::pipeline::{DriveSource, DriveSpec, ImuSource, NavigationSpec, StudySpec};
use crate::engine::{Outputs, Resources};
use crate::imu_log::ImuLog;
use crate::io::artefact::{CsvTable, num};
use crate::nav::outage::OutageWindow;
use crate::sim::rng;
use crate::stochastic::summary_stats::{
    Anees, BootstrapInterval, BootstrapOptions, PairedComparison, Summary, anees,
    paired_ratio_of_means, summarize,
};

/// The kind's name in stage ids.
pub(super) const NAME: &str = "study";

/// Version of this stage's algorithm; bump when its outputs would change (2: the attitude
/// ANEES).
pub(super) const VERSION: u32 = 2;

/// What a cluster job of this kind asks for by default (N realisations × variants of a
/// drive: 50 × 2 of a 30-minute 200 Hz drive in under a minute on 2 cores here).
pub(super) const RESOURCES: Resources = Resources {
    cpus: 2,
    memory_mib: 8192,
    time_min: 240,
};

/// The random stream of the outage-start jitter ("JITR").
const JITTER_STREAM: u64 = 0x4a49_5452;

/// Degrees of freedom of the position and of the attitude NEES.
const NEES_DOF: usize = 3;

/// One variant on one realisation.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct VariantResult {
    /// Maximum horizontal error per outage [m] (`None`: not evaluated).
    max_horizontal_m: Vec<Option<f64>>,
    /// Position NEES at the outage epochs, outage by outage.
    position_nees: Vec<Vec<f64>>,
    /// Attitude NEES at the same epochs (empty where the truth has no attitude).
    attitude_nees: Vec<Vec<f64>>,
}

/// What a NEES measures.
#[derive(Clone, Copy, Debug)]
enum Quantity {
    Position,
    Attitude,
}

impl Quantity {
    fn name(self) -> &'static str {
        match self {
            Self::Position => "position",
            Self::Attitude => "attitude",
        }
    }
}

impl VariantResult {
    /// The NEES of `quantity` at the outage epochs, outage by outage.
    fn nees(&self, quantity: Quantity) -> &[Vec<f64>] {
        match quantity {
            Quantity::Position => &self.position_nees,
            Quantity::Attitude => &self.attitude_nees,
        }
    }
}

/// One realisation.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Realisation {
    seed: u64,
    /// Its outage windows, from the filter start [s].
    windows_s: Vec<[f64; 2]>,
    /// One per variant, in filter order.
    variants: Vec<VariantResult>,
}

/// The summary of one group (outage or "rms", variant).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GroupSummary {
    /// Outage number (1-based) or `rms` (the RMS over the outages of each realisation).
    pub outage: String,
    pub variant: String,
    pub summary: Summary,
    /// The values, realisation by realisation [m] (for the report's strip plots).
    pub values: Vec<f64>,
}

/// Variant A against variant B over the realisations.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PairRow {
    /// Outage number or `all` (the RMS over the outages).
    pub outage: String,
    pub variant_a: String,
    pub variant_b: String,
    pub comparison: PairedComparison,
}

/// The consistency of one variant's position or attitude error over the realisations.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct VariantConsistency {
    pub variant: String,
    /// `position` (NED error [m] against the position covariance) or `attitude` (the
    /// misalignment φ [rad] against the covariance of the φ states).
    pub quantity: String,
    /// ANEES at the outage epochs (epochs aligned by their index inside each outage, as many
    /// per outage as the shortest realisation has).
    pub anees: Anees,
}

/// The stage's result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StudySummary {
    pub drive: String,
    pub realisations: usize,
    pub seeds: [u64; 2],
    pub outage_jitter_s: f64,
    pub confidence: f64,
    pub variants: Vec<String>,
    /// Outage windows of the first realisation, from the filter start [s].
    pub windows_s: Vec<[f64; 2]>,
    pub groups: Vec<GroupSummary>,
    pub pairs: Vec<PairRow>,
    pub consistency: Vec<VariantConsistency>,
}

/// Plan `study/<drive>` for every simulated drive when the pipeline has `[study]`: it reads
/// what the drive and every variant's models read.
pub(super) fn plan(b: &mut Planner<'_>, scope: Scope<'_>) {
    let (Scope::Pipeline, Some(nav), Some(study)) = (scope, &b.p.navigation, &b.p.study) else {
        return;
    };
    for d in nav
        .drives
        .iter()
        .filter(|d| d.source != DriveSource::Recorded)
    {
        let (mut reads, mut params) = drive::inputs(b.p, nav, d);
        params["study"] = json!(study);
        params["filters"] = json!(nav.filters);
        let mut models = serde_json::Map::new();
        for f in &nav.filters {
            let from = f.models_from.as_deref().unwrap_or(&d.unit);
            let (r, m) = super::navigate::model_inputs(b.p, from, f);
            reads.extend(r);
            if !m.is_null() {
                models.insert(f.name.clone(), m);
            }
        }
        params["models"] = serde_json::Value::Object(models);
        b.push(
            StageId::Study {
                drive: d.unit.clone(),
            },
            (NAME, VERSION),
            &reads,
            params,
            Vec::new(),
        );
    }
}

/// Where the realisations' IMU errors come from.
enum Noise<'a> {
    /// Simulated from a unit's static models.
    Models(&'a crate::sim::static_log::StaticSpec),
    /// Disjoint segments of a unit's recorded static log, `per` samples each.
    Recorded { log: ImuLog, per: usize, unit: String },
}

/// `study/<drive>`: every variant on every realisation, then the summaries.
pub(super) fn run(ctx: &Ctx<'_>, drive: &str) -> Result<Outputs, StageError> {
    let nav = ctx.p.navigation.as_ref().expect("planned with navigation");
    let study = ctx.p.study.as_ref().expect("planned with [study]");
    let d = nav
        .drives
        .iter()
        .find(|d| d.unit == drive)
        .expect("a planned drive");
    let fail = |e: DriveError| StageError::analysis(format_args!("study of drive `{drive}`"), e);
    let models: Vec<VariantModel> = nav
        .filters
        .iter()
        .map(|f| super::navigate::variant_model(ctx, drive, f))
        .collect::<Result<_, _>>()?;
    let n = study.realisations as usize;
    let noise = match &d.source {
        DriveSource::SimulatedRecordedNoise { noise_unit } => {
            let log = super::ingest::imu_log(ctx, noise_unit, Role::Static)?;
            Noise::Recorded {
                per: log.len() / n,
                log,
                unit: noise_unit.clone(),
            }
        }
        DriveSource::SimulatedModelNoise => match &ctx.p.unit(drive).static_log {
            Some(ImuSource::Simulated(models)) => Noise::Models(models),
            _ => return Err(fail(DriveError("no simulated static log".into()))),
        },
        DriveSource::Recorded => unreachable!("studies are planned for simulated drives"),
    };
    let id = StageId::Study {
        drive: drive.to_owned(),
    };
    let finished = AtomicUsize::new(0);
    let realisations: Vec<Realisation> = (0..n)
        .into_par_iter()
        .map(|r| {
            let done = realise(ctx, nav, d, study, &noise, &models, r);
            let k = finished.fetch_add(1, Ordering::Relaxed) + 1;
            ctx.step(&id, "realisations", k, n);
            done
        })
        .collect::<Result<_, _>>()
        .map_err(fail)?;
    let names: Vec<String> = models.iter().map(|m| m.name.clone()).collect();
    let summary = summarise(drive, study, &names, &realisations)
        .map_err(|e| StageError::analysis(format_args!("study of drive `{drive}`"), e))?;
    let dir = format!("{drive}/navigation");
    let mut out = Outputs::new(&summary);
    for (name, table) in [
        ("study.csv", study_table(&summary)),
        ("paired.csv", paired_table(&summary)),
        ("consistency.csv", consistency_table(&summary)),
        ("realisations.csv", realisations_table(&names, &realisations)),
    ] {
        out.file(format!("{dir}/{name}"), table.to_text().into_bytes());
    }
    Ok(out)
}

/// Realisation `r`: the drive simulated with seed `seed + r`, started as the drive is, every
/// variant filtered and evaluated.
fn realise(
    ctx: &Ctx<'_>,
    nav: &NavigationSpec,
    d: &DriveSpec,
    study: &StudySpec,
    noise: &Noise<'_>,
    models: &[VariantModel],
    r: usize,
) -> Result<Realisation, DriveError> {
    let unit = ctx.p.unit(&d.unit);
    let mut cfg = nav.simulated.clone().expect("validated trajectory");
    cfg.seed = study.seed.wrapping_add(r as u64);
    let lever = unit.nav.lever_arm_b_m;
    let data: DriveData = match noise {
        Noise::Models(spec) => drive::simulated_drive(&cfg, lever, None, Some(spec))?.0,
        Noise::Recorded { log, per, unit } => {
            let segment = log.segment(r * per..(r + 1) * per);
            drive::simulated_drive(&cfg, lever, Some(&segment), None)
                .map_err(|e| {
                    DriveError(format!(
                        "{} realisations share the {} samples of the static log of `{unit}` ({per} each): {e}",
                        study.realisations,
                        log.len()
                    ))
                })?
                .0
        }
    };
    let mut windows = drive::windows(&data, nav)?;
    jitter(&mut windows, study, cfg.seed);
    let (start, _) = drive::start_of(unit, d, nav);
    let prepared = drive::prepare(&data, &unit.nav, &windows, start, cfg.seed)?;
    let t0 = prepared.report.time_s;
    let mut variants = Vec::with_capacity(models.len());
    for model in models {
        let init = initialisation(&prepared.init, &prepared.report, model);
        let input = FilterInput {
            init: &init,
            increments: &prepared.increments,
            gnss: &data.gnss,
            reference: &data.reference,
            alignment: data.alignment,
            windows: &windows,
            standstill: &prepared.standstill,
        };
        let run = filter_variant(&input, &unit.nav, model.clone())
            .map_err(|e| DriveError(format!("realisation {r}: {e}")))?;
        let mut position_nees = vec![Vec::new(); windows.len()];
        let mut attitude_nees = vec![Vec::new(); windows.len()];
        for s in &run.report.samples {
            let Some(o) = s.outage else { continue };
            if let Some(e) = s.nees {
                position_nees[o].push(e);
            }
            if let Some(e) = s.att_nees {
                attitude_nees[o].push(e);
            }
        }
        variants.push(VariantResult {
            max_horizontal_m: (0..windows.len())
                .map(|i| {
                    run.report
                        .outages
                        .iter()
                        .find(|o| o.index == i)
                        .map(|o| o.max_horizontal_m)
                })
                .collect(),
            position_nees,
            attitude_nees,
        });
    }
    Ok(Realisation {
        seed: cfg.seed,
        windows_s: windows
            .iter()
            .map(|w| [w.start_s - t0, w.end_s - t0])
            .collect(),
        variants,
    })
}

/// Move each window's start and end by one uniform draw in ±`outage_jitter_s` (stream of
/// the realisation's seed).
fn jitter(windows: &mut [OutageWindow], study: &StudySpec, seed: u64) {
    if study.outage_jitter_s == 0.0 {
        return;
    }
    let mut rng = rng::stream(seed, JITTER_STREAM);
    for w in windows {
        let shift = rng.random_range(-study.outage_jitter_s..=study.outage_jitter_s);
        w.start_s += shift;
        w.end_s += shift;
    }
}

/// The summaries of the realisations.
fn summarise(
    drive: &str,
    study: &StudySpec,
    names: &[String],
    realisations: &[Realisation],
) -> Result<StudySummary, crate::stochastic::summary_stats::StatsError> {
    let outages = realisations[0].windows_s.len();
    // values[o][v]: variant v's maximum over the realisations for outage o; o == outages is
    // the RMS over the outages.
    let mut values = vec![vec![Vec::new(); names.len()]; outages + 1];
    for r in realisations {
        for (v, res) in r.variants.iter().enumerate() {
            let maxima: Vec<f64> = res.max_horizontal_m.iter().flatten().copied().collect();
            for (o, m) in res.max_horizontal_m.iter().enumerate() {
                if let Some(m) = m {
                    values[o][v].push(*m);
                }
            }
            if maxima.len() == outages && outages > 0 {
                let rms = (maxima.iter().map(|x| x * x).sum::<f64>() / outages as f64).sqrt();
                values[outages][v].push(rms);
            }
        }
    }
    let label = |o: usize| {
        if o == outages {
            "rms".to_owned()
        } else {
            (o + 1).to_string()
        }
    };
    let mut groups = Vec::new();
    for (o, per_variant) in values.iter().enumerate() {
        for (name, vals) in names.iter().zip(per_variant) {
            if vals.is_empty() {
                continue;
            }
            groups.push(GroupSummary {
                outage: label(o),
                variant: name.clone(),
                summary: summarize(vals)?,
                values: vals.clone(),
            });
        }
    }
    let options = BootstrapOptions {
        resamples: study.bootstrap_resamples as usize,
        confidence: study.confidence,
        seed: study.seed,
        interval: BootstrapInterval::Bca,
    };
    let mut pairs = Vec::new();
    for (o, per_variant) in values.iter().enumerate() {
        for (a, va) in per_variant.iter().enumerate() {
            for (b, vb) in per_variant.iter().enumerate().skip(a + 1) {
                if va.len() != realisations.len() || vb.len() != realisations.len() {
                    continue;
                }
                pairs.push(PairRow {
                    outage: if o == outages {
                        "all".to_owned()
                    } else {
                        label(o)
                    },
                    variant_a: names[a].clone(),
                    variant_b: names[b].clone(),
                    comparison: paired_ratio_of_means(va, vb, &options)?,
                });
            }
        }
    }
    let mut consistency = Vec::new();
    for (v, name) in names.iter().enumerate() {
        for quantity in [Quantity::Position, Quantity::Attitude] {
            let rows = aligned(realisations, outages, |r| r.variants[v].nees(quantity));
            if rows.first().is_some_and(|r| !r.is_empty()) {
                consistency.push(VariantConsistency {
                    variant: name.clone(),
                    quantity: quantity.name().to_owned(),
                    anees: anees(&rows, NEES_DOF, study.confidence)?,
                });
            }
        }
    }
    Ok(StudySummary {
        drive: drive.to_owned(),
        realisations: realisations.len(),
        seeds: [
            study.seed,
            study.seed.wrapping_add(realisations.len() as u64 - 1),
        ],
        outage_jitter_s: study.outage_jitter_s,
        confidence: study.confidence,
        variants: names.to_vec(),
        windows_s: realisations[0].windows_s.clone(),
        groups,
        pairs,
        consistency,
    })
}

/// Per realisation the NEES `nees(r)[o][k]` of the epochs inside the outages, epoch k of
/// outage o aligned over the realisations and cut to the shortest realisation's count.
fn aligned<'a>(
    realisations: &'a [Realisation],
    outages: usize,
    nees: impl Fn(&'a Realisation) -> &'a [Vec<f64>],
) -> Vec<Vec<f64>> {
    let per_outage: Vec<usize> = (0..outages)
        .map(|o| {
            realisations
                .iter()
                .map(|r| nees(r)[o].len())
                .min()
                .unwrap_or(0)
        })
        .collect();
    realisations
        .iter()
        .map(|r| {
            (0..outages)
                .flat_map(|o| &nees(r)[o][..per_outage[o]])
                .copied()
                .collect()
        })
        .collect()
}

/// `study.csv`: outage, variant, realisations, mean_m, median_m, p05_m, p95_m.
fn study_table(s: &StudySummary) -> CsvTable {
    let mut t = CsvTable::new(&[
        "outage",
        "variant",
        "realisations",
        "mean_m",
        "median_m",
        "p05_m",
        "p95_m",
    ]);
    for g in &s.groups {
        let m = &g.summary;
        t.push(vec![
            g.outage.clone(),
            g.variant.clone(),
            m.count.to_string(),
            num(m.mean),
            num(m.median),
            num(m.p05),
            num(m.p95),
        ]);
    }
    t
}

/// `paired.csv`: outage or `all`, variant_a, variant_b, ratio_of_means, ratio_ci_low,
/// ratio_ci_high, win_share (of variant a) and its interval.
fn paired_table(s: &StudySummary) -> CsvTable {
    let mut t = CsvTable::new(&[
        "outage",
        "variant_a",
        "variant_b",
        "ratio_of_means",
        "ratio_ci_low",
        "ratio_ci_high",
        "win_share",
        "win_share_ci_low",
        "win_share_ci_high",
    ]);
    for p in &s.pairs {
        let c = &p.comparison;
        t.push(vec![
            p.outage.clone(),
            p.variant_a.clone(),
            p.variant_b.clone(),
            num(c.ratio_of_means),
            num(c.ratio_ci_low),
            num(c.ratio_ci_high),
            num(c.a_below_b.share),
            num(c.a_below_b.ci_low),
            num(c.a_below_b.ci_high),
        ]);
    }
    t
}

/// `consistency.csv`: per variant and quantity (position, attitude) the ANEES at the outage
/// epochs, its band and verdict.
fn consistency_table(s: &StudySummary) -> CsvTable {
    let mut t = CsvTable::new(&[
        "variant",
        "quantity",
        "realisations",
        "epochs",
        "dof",
        "anees",
        "band_low",
        "band_high",
        "verdict",
        "epochs_inside_band",
    ]);
    for c in &s.consistency {
        let a = &c.anees;
        t.push(vec![
            c.variant.clone(),
            c.quantity.clone(),
            a.realisations.to_string(),
            a.epochs.to_string(),
            a.dof.to_string(),
            num(a.overall),
            num(a.band.0),
            num(a.band.1),
            verdict(a).to_owned(),
            num(a.epochs_inside),
        ]);
    }
    t
}

/// `consistent`, `optimistic` or `pessimistic`.
fn verdict(a: &Anees) -> &'static str {
    use crate::stochastic::summary_stats::Consistency;
    match a.consistency {
        Consistency::Consistent => "consistent",
        Consistency::Optimistic => "optimistic",
        Consistency::Pessimistic => "pessimistic",
    }
}

/// `realisations.csv`: realisation, seed, outage, start_s, end_s, then the maximum
/// horizontal error of each variant [m].
fn realisations_table(names: &[String], realisations: &[Realisation]) -> CsvTable {
    let mut header: Vec<String> = ["realisation", "seed", "outage", "start_s", "end_s"]
        .map(str::to_owned)
        .to_vec();
    header.extend(names.iter().map(|n| format!("{n}_max_horizontal_m")));
    let mut t = CsvTable::with_columns(header);
    for (i, r) in realisations.iter().enumerate() {
        for (o, w) in r.windows_s.iter().enumerate() {
            let mut row = vec![
                i.to_string(),
                r.seed.to_string(),
                (o + 1).to_string(),
                num(w[0]),
                num(w[1]),
            ];
            row.extend(r.variants.iter().map(|v| {
                v.max_horizontal_m[o].map_or_else(String::new, num)
            }));
            t.push(row);
        }
    }
    t
}

/// Every study of the plan, in plan order.
pub(crate) fn studies(ctx: &Ctx<'_>) -> Result<Vec<StudySummary>, StageError> {
    let mut out = Vec::new();
    for s in ctx.stages() {
        if let StageId::Study { .. } = &s.id {
            out.push(ctx.result(&s.id)?);
        }
    }
    Ok(out)
}

/// The study's part of `summary.txt`.
pub(crate) fn text(s: &StudySummary) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "\nnavigation study: drive `{}`, {} realisations (seeds {}…{}), maximum horizontal error per outage [m]: mean [p05, p95]",
        s.drive, s.realisations, s.seeds[0], s.seeds[1]
    );
    let _ = write!(t, "  {:>7}", "outage");
    for v in &s.variants {
        let _ = write!(t, "  {v:>28}");
    }
    let _ = writeln!(t);
    let mut outages: Vec<&str> = Vec::new();
    for g in &s.groups {
        if !outages.contains(&g.outage.as_str()) {
            outages.push(&g.outage);
        }
    }
    for o in outages {
        let _ = write!(t, "  {o:>7}");
        for v in &s.variants {
            match s.groups.iter().find(|g| g.outage == o && &g.variant == v) {
                Some(g) => {
                    let m = &g.summary;
                    let _ = write!(
                        t,
                        "  {:>28}",
                        format!("{:.2} [{:.2}, {:.2}]", m.mean, m.p05, m.p95)
                    );
                }
                None => {
                    let _ = write!(t, "  {:>28}", "—");
                }
            }
        }
        let _ = writeln!(t);
    }
    for p in s.pairs.iter().filter(|p| p.outage == "all") {
        let _ = writeln!(t, "  {}", s.pair_sentence(p));
    }
    for c in &s.consistency {
        let _ = writeln!(t, "  {}", s.consistency_sentence(c));
    }
    t
}

impl StudySummary {
    /// The paired comparison of `p` over the realisations, in words (summary.txt and the
    /// report).
    pub(crate) fn pair_sentence(&self, p: &PairRow) -> String {
        let c = &p.comparison;
        format!(
            "Mean over {} realisations of the RMS of the per-outage maxima, `{}` / `{}`: {:.3} ({:.0} % bootstrap BCa interval [{:.3}, {:.3}], {} resamples); `{}` has the smaller RMS on {:.0} % of the realisations (Wilson interval [{:.0} %, {:.0} %]).",
            c.realisations,
            p.variant_a,
            p.variant_b,
            c.ratio_of_means,
            100.0 * self.confidence,
            c.ratio_ci_low,
            c.ratio_ci_high,
            c.options.resamples,
            p.variant_a,
            100.0 * c.a_below_b.share,
            100.0 * c.a_below_b.ci_low,
            100.0 * c.a_below_b.ci_high,
        )
    }

    /// The ANEES of `c` against its band, in words.
    pub(crate) fn consistency_sentence(&self, c: &VariantConsistency) -> String {
        let a = &c.anees;
        format!(
            "`{}`: {} ANEES over the outage epochs {:.2} ({} dof; {:.0} % band for {} realisations [{:.2}, {:.2}]): {}; {:.0} % of the {} epochs inside the band.",
            c.variant,
            c.quantity,
            a.overall,
            a.dof,
            100.0 * self.confidence,
            a.realisations,
            a.band.0,
            a.band.1,
            verdict(a),
            100.0 * a.epochs_inside,
            a.epochs,
        )
    }
}
