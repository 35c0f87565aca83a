//! `[executor.slurm]` → [`SlurmSpec`]: the partition, further `sbatch` options, and per
//! stage kind the cores, memory (`"4 GiB"`, `"512 MiB"`) and wall time (`"30 min"`) of its
//! jobs. Kind names are checked against the plan when a cluster run starts (the stage kinds
//! are not the configuration's to know).

use toml::Spanned;

use crate::config::pipeline::{ResourceOverride, SlurmSpec};
use crate::config::schema::RawSlurm;
use crate::config::units::{Dimension, parse_quantity_as};
use crate::config::validate::Validator;

/// Validate `[executor.slurm]`.
pub(crate) fn slurm_spec(v: &mut Validator, raw: Spanned<RawSlurm>) -> SlurmSpec {
    let r = raw.into_inner();
    let mut resources = std::collections::BTreeMap::new();
    for (kind, res) in r.resources {
        let res = res.into_inner();
        let mut o = ResourceOverride::default();
        if let Some(c) = res.cpus {
            if *c.get_ref() == 0 {
                v.report(c.span(), "a job needs at least one core", None);
            }
            o.cpus = Some(*c.get_ref());
        }
        if let Some(m) = res.memory {
            match memory_mib(m.get_ref()) {
                Some(mib) => o.memory_mib = Some(mib),
                None => v.report(
                    m.span(),
                    format!("`{}` is no amount of memory", m.get_ref()),
                    Some("e.g. \"4 GiB\", \"512 MiB\" or \"2 GB\"".into()),
                ),
            }
        }
        if let Some(t) = res.time {
            match parse_quantity_as(t.get_ref(), Dimension::TIME) {
                Ok(s) if s > 0.0 => o.time_min = Some((s / 60.0).ceil() as u64),
                _ => v.report(
                    t.span(),
                    format!("`{}` is no positive duration", t.get_ref()),
                    Some("e.g. \"30 min\" or \"2 h\" (Slurm counts whole minutes)".into()),
                ),
            }
        }
        resources.insert(kind, o);
    }
    SlurmSpec {
        partition: r.partition,
        args: r.args.unwrap_or_default(),
        resources,
    }
}

/// `text` as MiB: a number with `KiB`/`MiB`/`GiB`/`TiB` (powers of 1024) or `KB`/`MB`/`GB`/`TB`
/// (powers of 1000), rounded up to whole MiB.
fn memory_mib(text: &str) -> Option<u64> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let value: f64 = t[..split].trim().parse().ok()?;
    let bytes = match t[split..].trim() {
        "KiB" => 1024.0,
        "MiB" => 1024.0 * 1024.0,
        "GiB" => 1024.0 * 1024.0 * 1024.0,
        "TiB" => 1024f64.powi(4),
        "KB" | "kB" => 1e3,
        "MB" => 1e6,
        "GB" => 1e9,
        "TB" => 1e12,
        _ => return None,
    };
    let mib = (value * bytes / (1024.0 * 1024.0)).ceil();
    (value.is_finite() && mib >= 1.0).then_some(mib as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_sizes_by_hand() {
        assert_eq!(memory_mib("4 GiB"), Some(4096));
        assert_eq!(memory_mib("512MiB"), Some(512));
        // 2 GB = 2e9 B = 1907.35 MiB, rounded up.
        assert_eq!(memory_mib("2 GB"), Some(1908));
        assert_eq!(memory_mib("1.5 GiB"), Some(1536));
        for bad in ["", "4", "GiB", "-1 GiB", "4 gibibytes", "0 MiB"] {
            assert_eq!(memory_mib(bad), None, "{bad}");
        }
    }
}
