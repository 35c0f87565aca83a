//! `[models]` → [`ModelsSpec`]: the model set (preset, list or nested), checked string by
//! string with errors pointing inside the offending model string, and the selection options.

use std::ops::Range;

use toml::Spanned;

use crate::config::pipeline::{Compat, GivenModel, ModelsSpec, UnitSpec};
use crate::config::schema::{
    RawAxisModel, RawCovariance, RawEvaluate, RawModels, RawOptimism, RawRule,
};
use crate::config::simulate::{axis_model, per_axis_models};
use crate::config::validate::Validator;
use crate::imu_log::ChannelId;
use crate::stochastic::gmwm::CiConvention;
use crate::stochastic::model::{Model, ModelSet};
use crate::stochastic::physical_model::PhysicalTerm;
use crate::stochastic::selection::{
    self, CovarianceSource, OptimismMethod, SelectionOptions, SelectionRule,
};
use crate::suggest::suggest;

/// The presets `set` accepts.
const PRESETS: [&str; 1] = ["paper-44"];

/// Validate `[models]` (`units`: the pipeline's units, for `joint`).
pub(crate) fn models_spec(
    v: &mut Validator,
    raw: Spanned<RawModels>,
    compat: Compat,
    units: &[UnitSpec],
) -> Option<ModelsSpec> {
    let span = raw.span();
    let m = raw.into_inner();
    let given = [m.set.is_some(), m.models.is_some(), m.nested.is_some()];
    if given.iter().filter(|g| **g).count() != 1 {
        v.report(
            span,
            "`[models]` takes exactly one of `set` (a preset), `models` (a list) and `nested`",
            Some("e.g. `set = \"paper-44\"` or `models = [\"3GM+WN+RW\", \"GM+WN\"]`".into()),
        );
        return None;
    }
    let set = if let Some(p) = &m.set {
        match ModelSet::preset(p.get_ref()) {
            Ok(s) => s,
            Err(_) => {
                let help = suggest(p.get_ref(), &PRESETS)
                    .map(|x| format!("did you mean `{x}`? "))
                    .unwrap_or_default();
                v.report(
                    p.span(),
                    format!("unknown model preset `{}`", p.get_ref()),
                    Some(format!(
                        "{help}presets: {}; or list models with `models = [...]`",
                        PRESETS.join(", ")
                    )),
                );
                return None;
            }
        }
    } else if let Some(list) = &m.models {
        let models: Vec<Model> = list.iter().filter_map(|s| model(v, s)).collect();
        if models.len() != list.len() {
            return None;
        }
        match ModelSet::from_models(models) {
            Ok(s) => s,
            Err(e) => {
                let at = list.first().map_or(span.clone(), Spanned::span);
                v.report(at, e.to_string(), None);
                return None;
            }
        }
    } else {
        let full = m.nested.as_ref().expect("one of the three");
        ModelSet::nested(&model(v, full)?)
    };

    let replicates = m.bootstrap_replicates.as_ref().map_or(50, |r| {
        if *r.get_ref() < 2 {
            v.report(r.span(), "a bootstrap needs at least 2 replicates", None);
        }
        *r.get_ref() as usize
    });
    let seed = m.seed.unwrap_or(1337);
    let mut options = SelectionOptions::default();
    options.fit.seed = seed;
    if let Some(st) = &m.starts {
        if *st.get_ref() == 0 {
            v.report(st.span(), "at least one start is needed", None);
        }
        options.fit.starts = *st.get_ref() as usize;
    }
    // The model-based covariance by default: in the Monte-Carlo study of docs/wic-selection.md
    // it ranks the true structure first at least as often as the bootstrap V (whose
    // expectation it is) and more often than the intervals, at a fraction of the
    // bootstrap's cost.
    let covariance = match m.covariance {
        Some(RawCovariance::Bootstrap) => CovarianceSource::Bootstrap { replicates, seed },
        Some(RawCovariance::Intervals) => CovarianceSource::Intervals,
        Some(RawCovariance::Analytic) | None => CovarianceSource::Analytic,
    };
    options.optimism = match m.optimism {
        Some(RawOptimism::Bootstrap) => OptimismMethod::Bootstrap { replicates, seed },
        _ => OptimismMethod::Asymptotic { covariance },
    };
    let alpha = match &m.adequacy_alpha {
        Some(a) if !(*a.get_ref() > 0.0 && *a.get_ref() < 1.0) => {
            v.report(a.span(), "`adequacy_alpha` must lie in (0, 1)", None);
            0.05
        }
        Some(a) => *a.get_ref(),
        None => 0.05,
    };
    options.rule = match m.rule {
        Some(RawRule::SmallestAdequate) => SelectionRule::SmallestAdequate { alpha },
        _ => SelectionRule::SmallestWic,
    };
    (options.compat, options.fit.ci.convention) = match compat {
        Compat::None => (selection::Compat::Correct, CiConvention::Correct),
        Compat::Simts => (selection::Compat::Simts, CiConvention::Simts),
    };
    let joint = m
        .joint
        .as_ref()
        .map_or_else(Vec::new, |j| joint(v, j, units));
    let evaluate = m
        .evaluate
        .iter()
        .flatten()
        .filter_map(|e| given_model(v, e))
        .collect();
    Some(ModelsSpec {
        set,
        options,
        joint,
        evaluate,
    })
}

/// `joint`: at least two distinct units, each with a static log.
fn joint(
    v: &mut Validator,
    list: &Spanned<Vec<Spanned<String>>>,
    units: &[UnitSpec],
) -> Vec<String> {
    if list.get_ref().len() < 2 {
        v.report(
            list.span(),
            "a joint fit needs at least two units",
            Some("e.g. `joint = [\"imu1\", \"imu2\"]`".into()),
        );
    }
    let ids: Vec<&str> = units.iter().map(|u| u.id.as_str()).collect();
    let mut out: Vec<String> = Vec::new();
    for id in list.get_ref() {
        let name = id.get_ref();
        match units.iter().find(|u| &u.id == name) {
            None => {
                let help = suggest(name, &ids)
                    .map(|x| format!("did you mean `{x}`? "))
                    .unwrap_or_default();
                v.report(
                    id.span(),
                    format!("no unit `{name}`"),
                    Some(format!("{help}units: {}", ids.join(", "))),
                );
            }
            Some(u) if u.static_log.is_none() && u.wv.is_none() => v.report(
                id.span(),
                format!("unit `{name}` has no static log or wavelet variance to fit"),
                None,
            ),
            Some(_) if out.contains(name) => {
                v.report(id.span(), format!("unit `{name}` is listed twice"), None);
            }
            Some(_) => out.push(name.clone()),
        }
    }
    out
}

/// The terms of one given axis model; a bias or no term at all is an error.
fn given_terms(
    v: &mut Validator,
    id: ChannelId,
    m: &Spanned<RawAxisModel>,
) -> Option<Vec<PhysicalTerm>> {
    if let Some(b) = &m.get_ref().bias {
        v.report(
            b.span(),
            "a constant bias does not enter the wavelet variance",
            Some("remove `bias`; give the noise terms only".into()),
        );
        return None;
    }
    match axis_model(v, id.sensor, m.get_ref()) {
        Some((_, terms)) if terms.is_empty() => {
            v.report(m.span(), format!("no error term given for {id}"), None);
            None
        }
        Some((_, terms)) => Some(terms),
        None => None,
    }
}

/// One `[[models.evaluate]]` entry.
fn given_model(v: &mut Validator, e: &Spanned<RawEvaluate>) -> Option<GivenModel> {
    let r = e.get_ref();
    let mut axes = Vec::new();
    let mut ok = true;
    // A sensor-wide model serves three axes: check it once.
    let mut checked: Vec<(Range<usize>, Option<Vec<PhysicalTerm>>)> = Vec::new();
    for (id, m) in per_axis_models(
        [&r.gyro, &r.accel],
        [
            &r.gyro_x, &r.gyro_y, &r.gyro_z, &r.accel_x, &r.accel_y, &r.accel_z,
        ],
    ) {
        if !checked.iter().any(|(span, _)| *span == m.span()) {
            let terms = given_terms(v, id, m);
            checked.push((m.span(), terms));
        }
        match &checked
            .iter()
            .find(|(span, _)| *span == m.span())
            .expect("checked")
            .1
        {
            Some(terms) => axes.push((id, terms.clone())),
            None => ok = false,
        }
    }
    if axes.is_empty() && ok {
        v.report(
            e.span(),
            format!("model `{}` describes no axis", r.name.get_ref()),
            Some("add e.g. `gyro = { wn = \"0.3 deg/√h\" }`".into()),
        );
        ok = false;
    }
    ok.then(|| GivenModel {
        name: r.name.get_ref().clone(),
        axes,
    })
}

/// One model string; a parse error points inside the string.
fn model(v: &mut Validator, s: &Spanned<String>) -> Option<Model> {
    match Model::parse(s.get_ref()) {
        Ok(m) => Some(m),
        Err(e) => {
            let whole = s.span();
            // The string's text starts after its opening quote.
            let at = e.span().map_or(whole.clone(), |r| {
                (whole.start + 1 + r.start)..(whole.start + 1 + r.end).min(whole.end)
            });
            v.report(
                at,
                e.to_string(),
                Some(
                    "models are sums of WN, QN, RW, DR and k GM (or AR1) terms, e.g. `3GM+WN+RW`"
                        .into(),
                ),
            );
            None
        }
    }
}
