//! Many units without repetition: `[defaults]` source tables merged key by key into every
//! unit's (the unit's own keys win), and `glob` units expanded into one unit per matching
//! static log. Both work on the raw tables, so every span still points into the file.

use std::ops::Range;
use std::path::Path;

use toml::Spanned;

use crate::config::schema::{RawDefaults, RawImuSource, RawUnit};
use crate::config::validate::Validator;

/// `own` with every key it leaves out taken from `default` (no source is created where the
/// unit declares none).
fn inherit(
    own: Option<Spanned<RawImuSource>>,
    default: Option<&Spanned<RawImuSource>>,
) -> Option<Spanned<RawImuSource>> {
    let (own, d) = match (own, default) {
        (Some(own), Some(d)) => (own, d.get_ref()),
        (own, _) => return own,
    };
    let span = own.span();
    let o = own.into_inner();
    let merged = RawImuSource {
        path: o.path.or_else(|| d.path.clone()),
        simulate: o.simulate.or_else(|| d.simulate.clone()),
        rate_hz: o.rate_hz.or_else(|| d.rate_hz.clone()),
        time: o.time.or_else(|| d.time.clone()),
        time_offset_s: o.time_offset_s.or_else(|| d.time_offset_s.clone()),
        gyro: o.gyro.or_else(|| d.gyro.clone()),
        accel: o.accel.or_else(|| d.accel.clone()),
        rotation: o.rotation.or_else(|| d.rotation.clone()),
        duplicates: o.duplicates.or(d.duplicates),
        nonfinite: o.nonfinite.or(d.nonfinite),
        out_of_range: o.out_of_range.or(d.out_of_range),
        gaps: o.gaps.or(d.gaps),
    };
    Some(Spanned::new(span, merged))
}

/// The units with defaults applied and globs expanded, each with its id and the span of its
/// table; data paths of globs resolve against `data_dir`.
pub(crate) fn expand_units(
    v: &mut Validator,
    units: Vec<Spanned<RawUnit>>,
    defaults: Option<&Spanned<RawDefaults>>,
    data_dir: &Path,
) -> Vec<(Spanned<String>, RawUnit, Range<usize>)> {
    let d = defaults.map(Spanned::get_ref);
    let mut out = Vec::new();
    for u in units {
        let span = u.span();
        let mut u = u.into_inner();
        u.static_log = inherit(u.static_log, d.and_then(|d| d.static_log.as_ref()));
        u.dynamic = inherit(u.dynamic, d.and_then(|d| d.dynamic.as_ref()));
        let Some(pattern) = u.glob.clone() else {
            match u.id.clone() {
                Some(id) => out.push((id, u, span)),
                None => v.report(
                    span,
                    "a `[[unit]]` needs an `id` (or a `glob` of static logs)",
                    Some("e.g. `id = \"imu1\"`".into()),
                ),
            }
            continue;
        };
        let Some(static_log) = &u.static_log else {
            v.report(
                pattern.span(),
                "a `glob` unit needs a `[unit.static]` table (or `[defaults.static]`) with the columns",
                None,
            );
            continue;
        };
        if static_log.get_ref().path.is_some() || static_log.get_ref().simulate.is_some() {
            v.report(
                static_log.span(),
                "with `glob`, the files come from the pattern: remove `path`/`simulate` here",
                None,
            );
            continue;
        }
        let files = glob_files(data_dir, pattern.get_ref());
        if files.is_empty() {
            v.report(
                pattern.span(),
                format!("no file matches `{}`", pattern.get_ref()),
                Some(format!(
                    "patterns are relative to `{}`; `*` and `?` match in the file name only",
                    data_dir.display()
                )),
            );
            continue;
        }
        for (relative, stem) in files {
            let mut one = u.clone();
            let mut source = one.static_log.take().expect("checked").into_inner();
            source.path = Some(Spanned::new(pattern.span(), relative));
            one.static_log = Some(Spanned::new(static_log.span(), source));
            let id = match &u.id {
                Some(prefix) => format!("{}{stem}", prefix.get_ref()),
                None => stem,
            };
            out.push((Spanned::new(pattern.span(), id), one, span.clone()));
        }
    }
    out
}

/// Files of `data_dir` matching `pattern` (wildcards in the last component only), sorted by
/// name: (path relative to `data_dir`, file stem without extensions).
fn glob_files(data_dir: &Path, pattern: &str) -> Vec<(String, String)> {
    let (folder, name) = pattern.rsplit_once('/').unwrap_or(("", pattern));
    let Ok(entries) = std::fs::read_dir(data_dir.join(folder)) else {
        return Vec::new();
    };
    let mut names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| wildcard_match(name, n))
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|n| {
            let stem = n.split('.').next().unwrap_or(&n).to_owned();
            let relative = if folder.is_empty() {
                n
            } else {
                format!("{folder}/{n}")
            };
            (relative, stem)
        })
        .collect()
}

/// Whether `name` matches `pattern`, where `*` matches any run of characters and `?` one.
pub(crate) fn wildcard_match(pattern: &str, name: &str) -> bool {
    let (p, n): (Vec<char>, Vec<char>) = (pattern.chars().collect(), name.chars().collect());
    // Greedy matching with backtracking to the last `*`: linear in practice.
    let (mut i, mut j) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while j < n.len() {
        if i < p.len() && (p[i] == '?' || p[i] == n[j]) {
            i += 1;
            j += 1;
        } else if i < p.len() && p[i] == '*' {
            star = Some((i, j));
            i += 1;
        } else if let Some((si, sj)) = star {
            i = si + 1;
            j = sj + 1;
            star = Some((si, sj + 1));
        } else {
            return false;
        }
    }
    p[i..].iter().all(|&c| c == '*')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcards() {
        for (p, n, want) in [
            ("imu*.csv.gz", "imu1.csv.gz", true),
            ("imu*.csv.gz", "imu12.csv.gz", true),
            ("imu*.csv.gz", "imu1.csv", false),
            ("imu?.csv.gz", "imu12.csv.gz", false),
            ("*", "anything", true),
            ("a*b*c", "axxbyyc", true),
            ("a*b*c", "axxbyy", false),
            ("exact", "exact", true),
            ("exact", "exactly", false),
        ] {
            assert_eq!(wildcard_match(p, n), want, "{p} vs {n}");
        }
    }

    #[test]
    fn glob_lists_sorted_files_with_their_stems() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("logs")).unwrap();
        for f in ["imu2.csv.gz", "imu1.csv.gz", "notes.txt"] {
            std::fs::write(dir.path().join("logs").join(f), "").unwrap();
        }
        assert_eq!(
            glob_files(dir.path(), "logs/imu*.csv.gz"),
            vec![
                ("logs/imu1.csv.gz".to_owned(), "imu1".to_owned()),
                ("logs/imu2.csv.gz".to_owned(), "imu2".to_owned()),
            ]
        );
        assert!(glob_files(dir.path(), "nowhere/*.csv").is_empty());
    }
}
