//! Progress of a run on stderr: on a terminal one spinner per running stage (with its
//! elapsed time) above a line of counts; otherwise one plain log line per finished stage.
//! Then the summary: how many stages ran, came from the cache, failed or were skipped, and
//! the time of each stage that ran.

use std::collections::HashMap;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::Duration;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How a stage of the run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Executed, in this wall time [s].
    Ran(f64),
    /// Its result came from the cache.
    Cached,
    /// Executed and failed (the message).
    Failed(String),
    /// Not executed because a stage it reads failed, or the run stopped.
    Skipped(String),
    /// Submitted as a cluster job (its id) by a detached run.
    Submitted(String),
}

/// The progress display of one run.
pub struct Progress {
    bars: Option<MultiProgress>,
    total: usize,
    done: Mutex<usize>,
    /// The spinner of each running stage, by id (for [`Progress::step`]).
    running: Mutex<HashMap<String, ProgressBar>>,
    /// Plain mode: the last tenth of its work each stage reported.
    tenths: Mutex<HashMap<String, usize>>,
}

/// A running stage's spinner (none in plain mode).
pub struct Running {
    bar: Option<ProgressBar>,
}

impl Progress {
    /// Progress for `total` stages to execute: spinners when stderr is a terminal.
    pub fn new(total: usize) -> Self {
        let bars = std::io::stderr()
            .is_terminal()
            .then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr()));
        Progress {
            bars,
            total,
            done: Mutex::new(0),
            running: Mutex::new(HashMap::new()),
            tenths: Mutex::new(HashMap::new()),
        }
    }

    /// Stage `id` has done `done` of its `total` units of `what` (e.g. realisations): its
    /// spinner says so; in plain mode a line at every further tenth.
    pub fn step(&self, id: &str, what: &str, done: usize, total: usize) {
        let total = total.max(1);
        if self.bars.is_some() {
            let running = self.running.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(bar) = running.get(id) {
                bar.set_message(format!("{id}: {done}/{total} {what}"));
            }
            return;
        }
        let tenth = 10 * done / total;
        let mut tenths = self.tenths.lock().unwrap_or_else(|e| e.into_inner());
        let last = tenths.entry(id.to_owned()).or_insert(0);
        if tenth > *last {
            *last = tenth;
            drop(tenths);
            self.println(&format!("        {id}: {done}/{total} {what}"));
        }
    }

    /// A line above the spinners (or on stderr).
    pub fn println(&self, line: &str) {
        match &self.bars {
            Some(b) => {
                let _ = b.println(line);
            }
            None => eprintln!("{line}"),
        }
    }

    /// Stage `id` starts.
    pub fn start(&self, id: &str) -> Running {
        let bar = self.bars.as_ref().map(|m| {
            let bar = m.add(ProgressBar::new_spinner());
            bar.set_style(
                ProgressStyle::with_template("  {spinner} {msg} {elapsed}")
                    .expect("a valid template"),
            );
            bar.set_message(id.to_owned());
            bar.enable_steady_tick(Duration::from_millis(120));
            self.running
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .insert(id.to_owned(), bar.clone());
            bar
        });
        Running { bar }
    }

    /// Stage `id` ended with `outcome`.
    pub fn finish(&self, running: Running, id: &str, outcome: &Outcome) {
        if let Some(bar) = running.bar {
            bar.finish_and_clear();
            self.running
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .remove(id);
        }
        let n = {
            let mut d = self.done.lock().unwrap_or_else(|e| e.into_inner());
            *d += 1;
            *d
        };
        let what = match outcome {
            Outcome::Ran(s) => format!("ran in {s:.2} s"),
            Outcome::Failed(_) => "FAILED".to_owned(),
            Outcome::Cached => "cached".to_owned(),
            Outcome::Skipped(why) => format!("skipped ({why})"),
            Outcome::Submitted(job) => format!("submitted as job {job}"),
        };
        self.println(&format!("[{n:>3}/{}] {id}: {what}", self.total));
    }
}

/// The end-of-run summary: counts, then the stages that ran, slowest first.
pub fn summary(outcomes: &[(String, Outcome)], wall_s: f64) -> String {
    let count = |f: fn(&Outcome) -> bool| outcomes.iter().filter(|(_, o)| f(o)).count();
    let mut t = format!(
        "stages: {} ran, {} cached, {} failed, {} skipped — {wall_s:.2} s\n",
        count(|o| matches!(o, Outcome::Ran(_))),
        count(|o| *o == Outcome::Cached),
        count(|o| matches!(o, Outcome::Failed(_))),
        count(|o| matches!(o, Outcome::Skipped(_))),
    );
    let submitted = count(|o| matches!(o, Outcome::Submitted(_)));
    if submitted > 0 {
        t.push_str(&format!(
            "  {submitted} submitted as cluster jobs: `driftlab status` follows them\n"
        ));
    }
    let mut ran: Vec<(&str, f64)> = outcomes
        .iter()
        .filter_map(|(id, o)| match o {
            Outcome::Ran(s) => Some((id.as_str(), *s)),
            _ => None,
        })
        .collect();
    ran.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(b.0)));
    for (id, s) in ran {
        t.push_str(&format!("  {s:>8.2} s  {id}\n"));
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_summary_counts_each_outcome_and_lists_the_slowest_first() {
        let o = vec![
            ("a".to_owned(), Outcome::Ran(0.5)),
            ("b".to_owned(), Outcome::Cached),
            ("c".to_owned(), Outcome::Ran(2.0)),
            ("d".to_owned(), Outcome::Failed("x".into())),
            ("e".to_owned(), Outcome::Skipped("upstream failed".into())),
        ];
        let s = summary(&o, 2.6);
        assert!(
            s.starts_with("stages: 2 ran, 1 cached, 1 failed, 1 skipped — 2.60 s\n"),
            "{s}"
        );
        let c = s.find("  c\n").unwrap();
        let a = s.find("  a\n").unwrap();
        assert!(c < a, "{s}");
    }
}
