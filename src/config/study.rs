//! `[study]` → [`StudySpec`]: the number of realisations of each simulated drive, their
//! seeds, the jitter of the outage starts and the level of the intervals. A study needs a
//! simulated drive (`[trajectory]`): a recorded drive has one realisation only.

use toml::Spanned;

use crate::config::pipeline::{DriveSource, NavigationSpec, StudySpec};
use crate::config::schema::RawStudy;
use crate::config::validate::Validator;

/// Validate `[study]` against the pipeline's navigation.
pub(crate) fn study_spec(
    v: &mut Validator,
    raw: Spanned<RawStudy>,
    nav: Option<&NavigationSpec>,
) -> Option<StudySpec> {
    let span = raw.span();
    let r = raw.into_inner();
    let simulated = nav.and_then(|n| {
        n.simulated
            .as_ref()
            .filter(|_| n.drives.iter().any(|d| d.source != DriveSource::Recorded))
    });
    let Some(trajectory) = simulated else {
        v.report(
            span,
            "a `[study]` needs a simulated drive (`[trajectory]` and `[filter.<name>]`)",
            Some("a recorded drive has a single realisation; add a `[trajectory]`".into()),
        );
        return None;
    };
    let mut ok = true;
    if *r.realisations.get_ref() < 2 {
        v.report(
            r.realisations.span(),
            "a study needs at least 2 realisations",
            Some("e.g. `realisations = 50`".into()),
        );
        ok = false;
    }
    let jitter = r.outage_jitter_s.map_or(0.0, |j| {
        if !(j.get_ref().is_finite() && *j.get_ref() >= 0.0) {
            v.report(j.span(), "`outage_jitter_s` must be ≥ 0 s", None);
            ok = false;
        }
        *j.get_ref()
    });
    let confidence = r.confidence.map_or(0.95, |c| {
        if !(*c.get_ref() > 0.0 && *c.get_ref() < 1.0) {
            v.report(c.span(), "`confidence` must lie in (0, 1), e.g. 0.95", None);
            ok = false;
        }
        *c.get_ref()
    });
    let resamples = r.bootstrap_resamples.map_or(2000, |b| {
        if *b.get_ref() < 100 {
            v.report(b.span(), "use at least 100 bootstrap resamples", None);
            ok = false;
        }
        *b.get_ref()
    });
    ok.then(|| StudySpec {
        realisations: *r.realisations.get_ref(),
        seed: r.seed.unwrap_or(trajectory.seed),
        outage_jitter_s: jitter,
        confidence,
        bootstrap_resamples: resamples,
    })
}
