//! The text summary of a run (`summary.txt`).

use std::fmt::Write as _;

use super::RunSummary;
use crate::config::Pipeline;

/// The text summary: one block per unit, numbers with their units.
pub(super) fn render(s: &RunSummary, p: &Pipeline, across_units: &str) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "{} — {}", s.pipeline, s.title);
    for u in &s.units {
        let _ = writeln!(t, "\nunit {}", u.id);
        if let Some(c) = &u.calibration_text {
            t.push_str(c);
            let _ = writeln!(
                t,
                "    applied to: {}",
                if u.calibrated.is_empty() {
                    "no log".to_owned()
                } else {
                    u.calibrated.join(", ")
                }
            );
        }
        for src in &u.imu {
            let _ = writeln!(
                t,
                "  {} log: {} samples at {:.3} Hz, {:.1} s — {}",
                src.role, src.samples, src.rate_hz, src.duration_s, src.origin
            );
            if let Some(c) = &src.checks {
                let _ = writeln!(
                    t,
                    "    checks: {} rows read, {} repeated rows ({} dropped), {} non-finite rows dropped, {} gaps > 1.5 intervals (longest interval {:.4} s)",
                    c.rows_read,
                    c.duplicate_rows,
                    c.duplicates_dropped,
                    c.nonfinite_rows_dropped,
                    c.gaps,
                    c.max_interval_s
                );
            }
            for ch in &src.channels {
                let _ = writeln!(
                    t,
                    "    {:<8} mean {:>+13.6e} {:<7} std {:>12.6e} {:<7} (mean {:+.6e} {}, std {:.6e} {})",
                    ch.channel,
                    ch.mean,
                    ch.unit,
                    ch.std,
                    ch.unit,
                    ch.mean_si,
                    ch.si_unit,
                    ch.std_si,
                    ch.si_unit
                );
            }
            if let Some(text) = &src.characterisation_text {
                t.push_str(text);
            }
        }
        if let Some(text) = &u.selection_text {
            t.push_str(text);
        }
        for (role, r) in &u.positions {
            let q: Vec<String> = r
                .by_quality
                .iter()
                .map(|(q, n)| format!("Q{q}: {n}"))
                .collect();
            let _ = writeln!(
                t,
                "  {role} log: {} epochs kept of {} ({}), {:.1} s — {}",
                r.epochs_kept,
                r.epochs_read,
                if q.is_empty() {
                    "no quality column".to_owned()
                } else {
                    q.join(", ")
                },
                r.duration_s,
                r.path.display()
            );
        }
    }
    t.push_str(across_units);
    for d in s.navigation.iter().flatten() {
        t.push_str(&d.text);
    }
    let _ = writeln!(t, "\nwritten: {}", p.output.join("summary.json").display());
    t
}
