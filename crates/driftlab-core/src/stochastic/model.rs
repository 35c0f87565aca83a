//! Error models as data: which processes of the catalogue ([`ProcessKind`]) a model sums,
//! parsed from strings such as `3GM+WN+RW`, `QN+WN+2*AR1+RW+DR` or `GM+WN`, and the model
//! sets a ranking runs over (explicit lists, the paper's 44 candidates, or every sub-model of
//! one full model).
//!
//! **Grammar.** A model string is one or more terms joined by `+` (spaces allowed around
//! terms, `+` and `*`). A term is an optional count and a process code: `X`, `kX` or `k*X`
//! with k ≥ 1 copies of X. Codes are those of [`ProcessKind::parse`] (`GM`, `AR1` — the same
//! kind —, `WN`, `QN`, `RW`, `DR`, any ASCII case). Terms may come in any order and GM terms
//! add up (`GM+2GM` is `3GM`).
//!
//! **Canonical form.** GM first, then WN, QN, RW, DR: `3GM+WN+RW`, `2GM+WN+QN+RW+DR`, `GM`
//! for one copy. Two models are equal exactly when their canonical forms are; the paper's
//! Table 4 writes `GM+WN+DR+RW` for what is `GM+WN+RW+DR` here (the index is kept).
//!
//! **Identifiability** (the reference packages' rules): at most one each of WN, QN, RW and
//! DR; any number of GM (here at most [`MAX_GM`]); and at most one parameter per wavelet
//! scale (GM has two parameters, φ and σ², the others one), checked against a given number
//! of scales by [`Model::check_identifiable`].
//!
//! **Parameter layout.** Processes, and so parameters, follow the canonical order: every GM
//! as (φ, σ²), then WN σ², QN Q², RW γ², DR ω — the order of
//! [`crate::stochastic::process::Process::implied_wv_gradient`] within each component.

use std::fmt;
use std::ops::Range;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::stochastic::process::ProcessKind;

/// Largest number of Gauss-Markov processes a model may hold (2 × 20 parameters would need
/// 2^40 samples to be identifiable).
pub const MAX_GM: usize = 20;

/// The single-instance kinds in canonical order (GM comes before them).
const SINGLES: [ProcessKind; 4] = [
    ProcessKind::WN,
    ProcessKind::QN,
    ProcessKind::RW,
    ProcessKind::DR,
];

/// What is wrong with a model string, a model list or a model for given data. Positions are
/// byte offsets into the string that was parsed (see [`ModelError::span`]), so a caller that
/// knows where the string sits in a file can point at the offending characters.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ModelError {
    /// Nothing but spaces.
    #[error("empty model `{text}`: expected process terms such as `3GM+WN+RW`")]
    Empty { text: String },
    /// `+` with nothing on one side (`GM++WN`, `+WN`, `WN+`).
    #[error("empty term at byte {offset} of `{text}`: a `+` must join two process terms")]
    EmptyTerm { text: String, offset: usize },
    /// A code that is not a process of the catalogue.
    #[error(
        "unknown process `{term}` at byte {offset} of `{text}`: expected GM (or AR1), WN, QN, \
         RW or DR"
    )]
    UnknownProcess {
        text: String,
        term: String,
        offset: usize,
    },
    /// A count that is not an integer in 1..=MAX_GM (`0GM`, `99GM`, `2.5*GM`).
    #[error(
        "invalid count `{count}` at byte {offset} of `{text}`: expected a whole number of \
         copies from 1 to {MAX_GM}"
    )]
    InvalidCount {
        text: String,
        count: String,
        offset: usize,
    },
    /// More than [`MAX_GM`] Gauss-Markov processes in total.
    #[error("`{text}` has {count} Gauss-Markov processes; at most {MAX_GM} are supported")]
    TooManyGm {
        text: String,
        count: usize,
        offset: usize,
        len: usize,
    },
    /// A second WN, QN, RW or DR (or a count above 1 on one of them).
    #[error(
        "{code} appears more than once in `{text}` (byte {offset}): a model has at most one \
         WN, QN, RW and DR; only GM may repeat"
    )]
    Repeated {
        text: String,
        code: &'static str,
        offset: usize,
        len: usize,
    },
    /// More parameters than wavelet scales.
    #[error(
        "model `{model}` has {parameters} parameters but the wavelet variance has only \
         {scales} scales: a model can have at most one parameter per scale"
    )]
    NotIdentifiable {
        model: String,
        parameters: usize,
        scales: usize,
    },
    /// A preset name that does not exist.
    #[error("unknown model set `{name}`: the presets are `paper-44`")]
    UnknownPreset { name: String },
    /// A model list with no models.
    #[error("the model set is empty: give at least one model")]
    EmptySet,
    /// The same model twice in a list (entries are 0-based).
    #[error("model list entries {first} and {second} are the same model `{model}`")]
    DuplicateInSet {
        model: String,
        first: usize,
        second: usize,
    },
    /// An entry of a model list failed to parse (`entry` is 0-based; the inner error's span
    /// is relative to that entry's string).
    #[error("model list entry {entry}: {source}")]
    InList {
        entry: usize,
        #[source]
        source: Box<ModelError>,
    },
}

impl ModelError {
    /// The offending byte range of the parsed string, when the error is about part of it
    /// (for [`ModelError::InList`], the range within the entry's string).
    pub fn span(&self) -> Option<Range<usize>> {
        match self {
            ModelError::Empty { text } => Some(0..text.len()),
            ModelError::EmptyTerm { offset, .. } => Some(*offset..*offset),
            ModelError::UnknownProcess { term, offset, .. } => Some(*offset..offset + term.len()),
            ModelError::InvalidCount { count, offset, .. } => Some(*offset..offset + count.len()),
            ModelError::TooManyGm { offset, len, .. }
            | ModelError::Repeated { offset, len, .. } => Some(*offset..offset + len),
            ModelError::InList { source, .. } => source.span(),
            ModelError::NotIdentifiable { .. }
            | ModelError::UnknownPreset { .. }
            | ModelError::EmptySet
            | ModelError::DuplicateInSet { .. } => None,
        }
    }

    /// For errors inside a model list, the 0-based entry; `None` otherwise.
    pub fn entry(&self) -> Option<usize> {
        match self {
            ModelError::InList { entry, .. } => Some(*entry),
            ModelError::DuplicateInSet { second, .. } => Some(*second),
            _ => None,
        }
    }
}

/// A stochastic error model: how many Gauss-Markov processes it sums and whether it has
/// white noise, quantization noise, a random walk and a drift. Always non-empty.
///
/// Serialised as its canonical string.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Model {
    gm: u8,
    wn: bool,
    qn: bool,
    rw: bool,
    dr: bool,
}

impl Model {
    /// A model with `gm` Gauss-Markov processes and the listed single-instance processes.
    ///
    /// # Errors
    /// [`ModelError::Empty`] when nothing is selected, [`ModelError::TooManyGm`] when
    /// `gm > MAX_GM`.
    pub fn new(gm: usize, wn: bool, qn: bool, rw: bool, dr: bool) -> Result<Model, ModelError> {
        if gm > MAX_GM {
            return Err(ModelError::TooManyGm {
                text: format!("{gm}GM"),
                count: gm,
                offset: 0,
                len: 0,
            });
        }
        let model = Model {
            gm: gm as u8,
            wn,
            qn,
            rw,
            dr,
        };
        if model.component_count() == 0 {
            return Err(ModelError::Empty {
                text: String::new(),
            });
        }
        Ok(model)
    }

    /// The model made of these processes (in any order).
    ///
    /// # Errors
    /// As [`Model::new`], and [`ModelError::Repeated`] for a second WN, QN, RW or DR (its
    /// offset is the index into `kinds`).
    pub fn from_kinds(kinds: &[ProcessKind]) -> Result<Model, ModelError> {
        let mut model = Model {
            gm: 0,
            wn: false,
            qn: false,
            rw: false,
            dr: false,
        };
        let mut gm = 0usize;
        for (i, &kind) in kinds.iter().enumerate() {
            if kind == ProcessKind::GM {
                gm += 1;
            } else if !model.set_single(kind) {
                return Err(ModelError::Repeated {
                    text: codes(kinds),
                    code: kind.code(),
                    offset: i,
                    len: 1,
                });
            }
        }
        Model::new(gm, model.wn, model.qn, model.rw, model.dr)
    }

    /// Parses a model string (see the module documentation for the grammar).
    ///
    /// # Errors
    /// A [`ModelError`] whose [`span`](ModelError::span) locates the problem in `text`.
    pub fn parse(text: &str) -> Result<Model, ModelError> {
        if text.trim().is_empty() {
            return Err(ModelError::Empty {
                text: text.to_owned(),
            });
        }
        let mut model = Model {
            gm: 0,
            wn: false,
            qn: false,
            rw: false,
            dr: false,
        };
        let mut gm_total = 0usize;
        let mut start = 0usize;
        for piece in text.split('+') {
            let end = start + piece.len();
            let (term, offset) = trim_with_offset(piece, start);
            start = end + 1;
            if term.is_empty() {
                // Point at the `+` that has nothing on one side.
                let at = if offset >= text.len() {
                    text.len()
                } else {
                    offset
                };
                return Err(ModelError::EmptyTerm {
                    text: text.to_owned(),
                    offset: at,
                });
            }
            // The count token: digits, plus what would make a malformed number (`2.5`, `-1`),
            // so that it is reported as a count rather than as an unknown process.
            let digits = term
                .bytes()
                .take_while(|b| b.is_ascii_digit() || matches!(b, b'.' | b',' | b'-' | b'_'))
                .count();
            let (count_text, rest) = term.split_at(digits);
            let mut rest_offset = offset + digits;
            let mut rest = rest;
            // An explicit `*` needs a count before it; a count may be followed by spaces.
            let (trimmed, skipped) = trim_start_with_len(rest);
            rest = trimmed;
            rest_offset += skipped;
            let had_star = rest.starts_with('*');
            if had_star {
                rest = &rest[1..];
                rest_offset += 1;
                let (trimmed, skipped) = trim_start_with_len(rest);
                rest = trimmed;
                rest_offset += skipped;
            }
            if (had_star && count_text.is_empty()) || (!count_text.is_empty() && rest.is_empty()) {
                // `*GM` or a bare number such as `3`.
                let bad = if count_text.is_empty() {
                    "*"
                } else {
                    count_text
                };
                return Err(ModelError::InvalidCount {
                    text: text.to_owned(),
                    count: bad.to_owned(),
                    offset,
                });
            }
            let count = if count_text.is_empty() {
                1
            } else {
                match count_text.parse::<usize>() {
                    Ok(k) if (1..=MAX_GM).contains(&k) => k,
                    _ => {
                        return Err(ModelError::InvalidCount {
                            text: text.to_owned(),
                            count: count_text.to_owned(),
                            offset,
                        });
                    }
                }
            };
            let Some(kind) = ProcessKind::parse(rest) else {
                return Err(ModelError::UnknownProcess {
                    text: text.to_owned(),
                    term: rest.to_owned(),
                    offset: rest_offset,
                });
            };
            if kind == ProcessKind::GM {
                gm_total += count;
                if gm_total > MAX_GM {
                    return Err(ModelError::TooManyGm {
                        text: text.to_owned(),
                        count: gm_total,
                        offset,
                        len: term.len(),
                    });
                }
            } else if count > 1 || !model.set_single(kind) {
                return Err(ModelError::Repeated {
                    text: text.to_owned(),
                    code: kind.code(),
                    offset,
                    len: term.len(),
                });
            }
        }
        model.gm = gm_total as u8;
        Ok(model)
    }

    /// Sets the flag of a single-instance kind; false if it was already set.
    fn set_single(&mut self, kind: ProcessKind) -> bool {
        let flag = match kind {
            ProcessKind::WN => &mut self.wn,
            ProcessKind::QN => &mut self.qn,
            ProcessKind::RW => &mut self.rw,
            ProcessKind::DR => &mut self.dr,
            ProcessKind::GM => unreachable!("GM is counted, not flagged"),
        };
        !std::mem::replace(flag, true)
    }

    /// Number of Gauss-Markov (AR1) processes.
    pub fn gm_count(&self) -> usize {
        usize::from(self.gm)
    }

    /// How many processes of this kind the model has (0 or 1 except for GM).
    pub fn count(&self, kind: ProcessKind) -> usize {
        match kind {
            ProcessKind::GM => self.gm_count(),
            ProcessKind::WN => usize::from(self.wn),
            ProcessKind::QN => usize::from(self.qn),
            ProcessKind::RW => usize::from(self.rw),
            ProcessKind::DR => usize::from(self.dr),
        }
    }

    /// True if the model has at least one process of this kind.
    pub fn has(&self, kind: ProcessKind) -> bool {
        self.count(kind) > 0
    }

    /// The processes in canonical order, GM repeated: e.g. [GM, GM, GM, WN, RW].
    pub fn kinds(&self) -> Vec<ProcessKind> {
        let mut kinds = vec![ProcessKind::GM; self.gm_count()];
        kinds.extend(SINGLES.into_iter().filter(|&k| self.has(k)));
        kinds
    }

    /// Number of processes.
    pub fn component_count(&self) -> usize {
        self.gm_count() + SINGLES.into_iter().filter(|&k| self.has(k)).count()
    }

    /// Number of parameters: 2 per GM, 1 per other process.
    pub fn parameter_count(&self) -> usize {
        self.kinds().into_iter().map(parameter_count).sum()
    }

    /// The canonical string, e.g. `3GM+WN+RW`.
    pub fn name(&self) -> String {
        self.to_string()
    }

    /// True if every process of `other` is also in `self` (GM counted), i.e. `other` is a
    /// sub-model of `self` (a model contains itself).
    pub fn contains(&self, other: &Model) -> bool {
        ProcessKind::ALL
            .into_iter()
            .all(|k| other.count(k) <= self.count(k))
    }

    /// # Errors
    /// [`ModelError::NotIdentifiable`] when the model has more parameters than `scales`.
    pub fn check_identifiable(&self, scales: usize) -> Result<(), ModelError> {
        let parameters = self.parameter_count();
        if parameters > scales {
            return Err(ModelError::NotIdentifiable {
                model: self.name(),
                parameters,
                scales,
            });
        }
        Ok(())
    }

    /// The smallest model containing every model of `models` ("common denominator": the
    /// largest GM count and every single-instance kind that occurs); `None` for no models.
    pub fn common_denominator<'a>(models: impl IntoIterator<Item = &'a Model>) -> Option<Model> {
        models.into_iter().copied().reduce(|a, b| Model {
            gm: a.gm.max(b.gm),
            wn: a.wn || b.wn,
            qn: a.qn || b.qn,
            rw: a.rw || b.rw,
            dr: a.dr || b.dr,
        })
    }

    /// Every non-empty sub-model: 0..=k GMs combined with any subset of the other
    /// processes, as `auto_imu` does; for `3GM+WN+QN+RW+DR` 4 × 16 − 1 = 63 models.
    ///
    /// Order: grouped by GM count 1, 2, …, k, then the models without GM (as in the paper's
    /// Table 4); within a group by number of other processes, then by canonical order of
    /// those processes (e.g. GM, GM+WN, GM+RW, GM+WN+RW).
    pub fn sub_models(&self) -> Vec<Model> {
        let present: Vec<ProcessKind> = SINGLES.into_iter().filter(|&k| self.has(k)).collect();
        let mut subsets: Vec<Vec<ProcessKind>> = (0u32..1 << present.len())
            .map(|mask| {
                present
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| mask & (1 << i) != 0)
                    .map(|(_, &k)| k)
                    .collect()
            })
            .collect();
        subsets.sort_by(|a, b| {
            a.len()
                .cmp(&b.len())
                .then_with(|| single_positions(a).cmp(&single_positions(b)))
        });
        let gm_order = (1..=self.gm_count()).chain(std::iter::once(0));
        let mut out = Vec::new();
        for gm in gm_order {
            for subset in &subsets {
                if gm == 0 && subset.is_empty() {
                    continue;
                }
                let mut kinds = vec![ProcessKind::GM; gm];
                kinds.extend(subset.iter().copied());
                out.push(Model::from_kinds(&kinds).expect("sub-model of a valid model"));
            }
        }
        out
    }
}

/// Number of parameters of one process of this kind.
pub fn parameter_count(kind: ProcessKind) -> usize {
    if kind == ProcessKind::GM { 2 } else { 1 }
}

/// Positions of single-instance kinds in canonical order, for sorting subsets.
fn single_positions(kinds: &[ProcessKind]) -> Vec<usize> {
    kinds
        .iter()
        .map(|k| SINGLES.iter().position(|s| s == k).expect("single kind"))
        .collect()
}

fn codes(kinds: &[ProcessKind]) -> String {
    kinds.iter().map(|k| k.code()).collect::<Vec<_>>().join("+")
}

/// `piece` without surrounding whitespace and the offset of what remains, given the
/// offset of `piece` itself.
fn trim_with_offset(piece: &str, offset: usize) -> (&str, usize) {
    let (start_trimmed, skipped) = trim_start_with_len(piece);
    (start_trimmed.trim_end(), offset + skipped)
}

fn trim_start_with_len(s: &str) -> (&str, usize) {
    let trimmed = s.trim_start();
    (trimmed, s.len() - trimmed.len())
}

impl fmt::Display for Model {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut terms = Vec::new();
        match self.gm {
            0 => {}
            1 => terms.push("GM".to_owned()),
            k => terms.push(format!("{k}GM")),
        }
        terms.extend(
            SINGLES
                .into_iter()
                .filter(|&k| self.has(k))
                .map(|k| k.code().to_owned()),
        );
        f.write_str(&terms.join("+"))
    }
}

impl FromStr for Model {
    type Err = ModelError;

    fn from_str(s: &str) -> Result<Model, ModelError> {
        Model::parse(s)
    }
}

impl TryFrom<String> for Model {
    type Error = ModelError;

    fn try_from(s: String) -> Result<Model, ModelError> {
        Model::parse(&s)
    }
}

impl From<Model> for String {
    fn from(model: Model) -> String {
        model.to_string()
    }
}

/// One candidate of a model set with its index (1-based; for `paper-44` the index of the
/// paper's Table 4), kept in every output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModelEntry {
    pub index: usize,
    pub model: Model,
}

/// An ordered set of distinct candidate models.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModelSet {
    /// `paper-44`, `nested(<full model>)` or `list`.
    pub name: String,
    pub entries: Vec<ModelEntry>,
}

impl ModelSet {
    /// The 44 candidates of the paper's Table 4 with their indices: for k = 1..5 GMs the
    /// eight models kGM, kGM+WN, kGM+DR, kGM+RW, kGM+WN+DR, kGM+WN+RW, kGM+DR+RW,
    /// kGM+WN+DR+RW at indices 8(k − 1) + 1 … 8k, then 41 WN, 42 DR, 43 RW, 44 DR+RW.
    /// (3GM+WN+RW is index 22; the paper's text says 23, which is 3GM+DR+RW in its table.)
    pub fn paper_44() -> ModelSet {
        // (WN, DR, RW) in the table's order within each block of eight.
        const BLOCK: [(bool, bool, bool); 8] = [
            (false, false, false),
            (true, false, false),
            (false, true, false),
            (false, false, true),
            (true, true, false),
            (true, false, true),
            (false, true, true),
            (true, true, true),
        ];
        let mut models = Vec::with_capacity(44);
        for gm in 1..=5 {
            for (wn, dr, rw) in BLOCK {
                models.push(Model::new(gm, wn, false, rw, dr).expect("valid"));
            }
        }
        for (wn, dr, rw) in [
            (true, false, false),
            (false, true, false),
            (false, false, true),
            (false, true, true),
        ] {
            models.push(Model::new(0, wn, false, rw, dr).expect("valid"));
        }
        ModelSet::indexed("paper-44".to_owned(), models)
    }

    /// Every non-empty sub-model of `full` (see [`Model::sub_models`]), indexed 1, 2, ….
    pub fn nested(full: &Model) -> ModelSet {
        ModelSet::indexed(format!("nested({full})"), full.sub_models())
    }

    /// An explicit list of model strings, indexed 1, 2, … in the given order.
    ///
    /// # Errors
    /// [`ModelError::EmptySet`], [`ModelError::InList`] (parse error of one entry) or
    /// [`ModelError::DuplicateInSet`] (two entries with the same canonical model).
    pub fn from_strings<S: AsRef<str>>(list: &[S]) -> Result<ModelSet, ModelError> {
        let models = list
            .iter()
            .enumerate()
            .map(|(entry, s)| {
                Model::parse(s.as_ref()).map_err(|e| ModelError::InList {
                    entry,
                    source: Box::new(e),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        ModelSet::from_models(models)
    }

    /// An explicit list of models, indexed 1, 2, … in the given order.
    ///
    /// # Errors
    /// [`ModelError::EmptySet`] or [`ModelError::DuplicateInSet`].
    pub fn from_models(models: Vec<Model>) -> Result<ModelSet, ModelError> {
        if models.is_empty() {
            return Err(ModelError::EmptySet);
        }
        for (second, model) in models.iter().enumerate() {
            if let Some(first) = models[..second].iter().position(|m| m == model) {
                return Err(ModelError::DuplicateInSet {
                    model: model.name(),
                    first,
                    second,
                });
            }
        }
        Ok(ModelSet::indexed("list".to_owned(), models))
    }

    /// A named preset: `paper-44`.
    ///
    /// # Errors
    /// [`ModelError::UnknownPreset`].
    pub fn preset(name: &str) -> Result<ModelSet, ModelError> {
        match name {
            "paper-44" => Ok(ModelSet::paper_44()),
            _ => Err(ModelError::UnknownPreset {
                name: name.to_owned(),
            }),
        }
    }

    fn indexed(name: String, models: Vec<Model>) -> ModelSet {
        let entries = models
            .into_iter()
            .enumerate()
            .map(|(i, model)| ModelEntry {
                index: i + 1,
                model,
            })
            .collect();
        ModelSet { name, entries }
    }

    /// Number of models.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True for a set without models.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The entry with this index.
    pub fn get(&self, index: usize) -> Option<&ModelEntry> {
        self.entries.iter().find(|e| e.index == index)
    }

    /// The common denominator of the set ([`Model::common_denominator`]): the reference's
    /// "full model", used to estimate the wavelet-variance covariance for the optimism.
    /// `None` for an empty set.
    pub fn largest(&self) -> Option<Model> {
        Model::common_denominator(self.entries.iter().map(|e| &e.model))
    }

    /// # Errors
    /// The first entry with more parameters than `scales` ([`ModelError::NotIdentifiable`]).
    pub fn check_identifiable(&self, scales: usize) -> Result<(), ModelError> {
        self.entries
            .iter()
            .try_for_each(|e| e.model.check_identifiable(scales))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(s: &str) -> Model {
        Model::parse(s).unwrap_or_else(|e| panic!("{s}: {e}"))
    }

    #[test]
    fn parses_and_canonicalises() {
        for (input, canonical) in [
            ("3GM+WN+RW", "3GM+WN+RW"),
            ("RW+WN+3GM", "3GM+WN+RW"),
            ("QN+WN+2*AR1+RW+DR", "2GM+WN+QN+RW+DR"),
            ("GM+WN", "GM+WN"),
            ("gm + wn", "GM+WN"),
            (" 2 * gm+ GM +dr ", "3GM+DR"),
            ("AR1+ar1", "2GM"),
            ("1WN", "WN"),
            ("1*RW", "RW"),
            ("DR+RW", "RW+DR"),
            ("5GM+WN+DR+RW", "5GM+WN+RW+DR"),
            ("20GM", "20GM"),
        ] {
            let model = m(input);
            assert_eq!(model.to_string(), canonical, "{input}");
            // The canonical form parses back to the same model.
            assert_eq!(m(canonical), model);
            assert_eq!(model.name().parse::<Model>().unwrap(), model);
        }
        let model = m("QN+WN+2*AR1+RW+DR");
        assert_eq!(model.gm_count(), 2);
        assert_eq!(model.component_count(), 6);
        assert_eq!(model.parameter_count(), 8);
        assert_eq!(
            model.kinds(),
            vec![
                ProcessKind::GM,
                ProcessKind::GM,
                ProcessKind::WN,
                ProcessKind::QN,
                ProcessKind::RW,
                ProcessKind::DR
            ]
        );
        assert!(model.has(ProcessKind::QN) && !m("GM").has(ProcessKind::WN));
        assert_eq!(
            Model::from_kinds(&[ProcessKind::RW, ProcessKind::GM, ProcessKind::WN]).unwrap(),
            m("GM+WN+RW")
        );
        assert_eq!(
            Model::new(3, true, false, true, false).unwrap(),
            m("3GM+WN+RW")
        );
    }

    #[test]
    fn parse_errors_say_what_and_where() {
        let cases: [(&str, Range<usize>, &str); 12] = [
            ("", 0..0, "empty model"),
            ("   ", 0..3, "empty model"),
            ("GM++WN", 3..3, "empty term"),
            ("+WN", 0..0, "empty term"),
            ("WN+", 3..3, "empty term"),
            ("3GM+XX+RW", 4..6, "unknown process `XX`"),
            ("3GM + BI", 6..8, "unknown process `BI`"),
            ("0GM+WN", 0..1, "invalid count `0`"),
            ("GM+2.5*WN", 3..6, "invalid count `2.5`"),
            ("WN+QN+WN", 6..8, "WN appears more than once"),
            ("2WN", 0..3, "WN appears more than once"),
            ("15GM+6*GM", 5..9, "21 Gauss-Markov processes"),
        ];
        for (input, span, message) in cases {
            let err = Model::parse(input).expect_err(input);
            assert_eq!(err.span(), Some(span.clone()), "{input}: {err}");
            assert!(
                err.to_string().contains(message),
                "{input}: `{err}` lacks `{message}`"
            );
        }
        // A bare count and a star without a count.
        assert!(matches!(
            Model::parse("3"),
            Err(ModelError::InvalidCount { .. })
        ));
        assert!(matches!(
            Model::parse("*GM"),
            Err(ModelError::InvalidCount { .. })
        ));
        assert!(matches!(
            Model::parse("99999999999999999999999GM"),
            Err(ModelError::InvalidCount { .. })
        ));
        let err = Model::parse("3GM+XX").unwrap_err();
        assert_eq!(&"3GM+XX"[err.span().unwrap()], "XX");
    }

    #[test]
    fn identifiability_counts_parameters_against_scales() {
        let model = m("3GM+WN+RW");
        assert_eq!(model.parameter_count(), 8);
        assert!(model.check_identifiable(8).is_ok());
        let err = model.check_identifiable(7).unwrap_err();
        assert_eq!(
            err,
            ModelError::NotIdentifiable {
                model: "3GM+WN+RW".to_owned(),
                parameters: 8,
                scales: 7
            }
        );
        assert!(err.to_string().contains("8 parameters"));
        assert!(err.span().is_none());
        assert!(ModelSet::paper_44().check_identifiable(13).is_ok());
        assert!(ModelSet::paper_44().check_identifiable(12).is_err());
    }

    #[test]
    fn serde_as_canonical_string() {
        fn is_serde<T: Serialize + for<'de> Deserialize<'de>>() {}
        is_serde::<Model>();
        is_serde::<ModelSet>();
        let model = m("RW+2GM");
        assert_eq!(String::from(model), "2GM+RW");
        assert_eq!(Model::try_from("2GM+RW".to_owned()).unwrap(), model);
        assert!(Model::try_from("2GM+FOO".to_owned()).is_err());
    }

    #[test]
    fn paper_44_is_table_4() {
        let set = ModelSet::paper_44();
        assert_eq!(set.name, "paper-44");
        assert_eq!(set.len(), 44);
        let indices: Vec<usize> = set.entries.iter().map(|e| e.index).collect();
        assert_eq!(indices, (1..=44).collect::<Vec<_>>());
        // Table 4, in the table's own spelling (GM+WN+DR+RW order).
        let block = [
            "GM",
            "GM+WN",
            "GM+DR",
            "GM+RW",
            "GM+WN+DR",
            "GM+WN+RW",
            "GM+DR+RW",
            "GM+WN+DR+RW",
        ];
        let mut table: Vec<String> = Vec::new();
        for k in 1..=5 {
            for b in block {
                table.push(if k == 1 {
                    b.to_owned()
                } else {
                    format!("{k}{b}")
                });
            }
        }
        table.extend(["WN", "DR", "RW", "DR+RW"].map(str::to_owned));
        for (entry, expected) in set.entries.iter().zip(&table) {
            assert_eq!(entry.model, m(expected), "index {}", entry.index);
        }
        assert_eq!(set.get(22).unwrap().model, m("3GM+WN+RW"));
        assert_eq!(set.get(23).unwrap().model, m("3GM+DR+RW"));
        assert_eq!(set.get(1).unwrap().model, m("GM"));
        assert_eq!(set.get(40).unwrap().model, m("5GM+WN+DR+RW"));
        assert_eq!(set.get(44).unwrap().model, m("DR+RW"));
        assert_eq!(set.largest(), Some(m("5GM+WN+RW+DR")));
        assert_eq!(ModelSet::preset("paper-44").unwrap(), set);
        assert!(matches!(
            ModelSet::preset("paper-45"),
            Err(ModelError::UnknownPreset { .. })
        ));
        // Distinct models.
        assert!(ModelSet::from_models(set.entries.iter().map(|e| e.model).collect()).is_ok());
    }

    #[test]
    fn nested_sub_models() {
        let full = m("3GM+WN+QN+RW+DR");
        let set = ModelSet::nested(&full);
        assert_eq!(set.len(), 63);
        assert_eq!(set.name, "nested(3GM+WN+QN+RW+DR)");
        let models: Vec<Model> = set.entries.iter().map(|e| e.model).collect();
        assert!(ModelSet::from_models(models.clone()).is_ok(), "distinct");
        assert!(models.iter().all(|s| full.contains(s)));
        assert!(models.contains(&full));
        assert_eq!(models[0], m("GM"));
        assert_eq!(models[1], m("GM+WN"));
        assert_eq!(models[15], m("GM+WN+QN+RW+DR"));
        assert_eq!(models[16], m("2GM"));
        assert_eq!(models[48], m("WN"));
        assert_eq!(*models.last().unwrap(), m("WN+QN+RW+DR"));
        assert_eq!(set.largest(), Some(full));
        // WN + 2*AR1 + RW gives 11 distinct models (the reference's example).
        assert_eq!(ModelSet::nested(&m("WN+2GM+RW")).len(), 11);
        assert_eq!(ModelSet::nested(&m("GM")).len(), 1);
    }

    #[test]
    fn model_lists() {
        let set = ModelSet::from_strings(&["GM+WN", "2GM", "WN+RW"]).unwrap();
        assert_eq!(set.name, "list");
        assert_eq!(
            set.entries[2],
            ModelEntry {
                index: 3,
                model: m("WN+RW")
            }
        );
        assert_eq!(set.largest(), Some(m("2GM+WN+RW")));
        let err = ModelSet::from_strings(&["GM", "GM+ZZ"]).unwrap_err();
        assert_eq!(err.entry(), Some(1));
        assert_eq!(err.span(), Some(3..5));
        assert!(
            err.to_string()
                .starts_with("model list entry 1: unknown process `ZZ`")
        );
        let err = ModelSet::from_strings(&["GM+WN", "2GM", "WN+AR1"]).unwrap_err();
        assert_eq!(
            err,
            ModelError::DuplicateInSet {
                model: "GM+WN".to_owned(),
                first: 0,
                second: 2
            }
        );
        assert_eq!(
            ModelSet::from_strings::<&str>(&[]).unwrap_err(),
            ModelError::EmptySet
        );
        assert!(m("3GM+WN+RW").contains(&m("2GM+RW")));
        assert!(!m("3GM+WN+RW").contains(&m("DR")));
        assert_eq!(Model::common_denominator(&[]), None);
    }
}
