//! The stage kinds of driftlab: one file (or folder) per kind owns everything of that kind —
//! its name and `VERSION`, how it joins the plan (its parameters, the files it reads, the
//! stages whose results it reads), its typed result, its body and its CSV/text writers.
//! This file is the catalogue the engine runs ([`Stages`]): the list below is the only
//! place a kind is registered, so adding a kind is one file plus one line there.
//!
//! ```text
//! calibrate/<u> ─► ingest/<u>/<static|dynamic|gnss|reference> ─► characterise/<u>
//!    ─► select/<u>, evaluate/<u> ─► joint, compare
//! ingest … ─► drive/<d> ─► navigate/<d>/<filter>          every result ─► report
//! ```
//!
//! A kind module provides `NAME`, `VERSION`, `plan(&mut Planner, Scope)` (adds its instances
//! for one unit or for the whole pipeline) and `run(&Ctx, fields of its id…)`.

mod finite;
mod summary;

use std::fmt;
use std::str::FromStr;

use crate::config::Pipeline;
use crate::config::pipeline::UnitSpec;
use crate::engine::{self, Catalogue, Outputs, Plan, Resources, ResultError};
use crate::io::error::IoError;
pub use characterise::{ChannelResult, characterise};
pub use drive::{DriveData, DriveError, Prepared, prepare, simulated_drive};
pub use ingest::load_imu;
pub use navigate::{
    Constraints, FilterInput, ModelSource, NavigateError, VariantModel, VariantRun, build_model,
    filter_variant,
};
pub use summary::RunSummary;

/// The context of a stage body.
pub(crate) type Ctx<'a> = engine::Ctx<'a, StageId>;

/// The plan builder kinds add their instances to.
pub(crate) type Planner<'a> = engine::Planner<'a, StageId>;

/// What a kind's `plan` is called for: each unit in pipeline order, then the pipeline.
#[derive(Clone, Copy)]
pub(crate) enum Scope<'a> {
    Unit(&'a UnitSpec),
    Pipeline,
}

/// Which source of a unit an ingest stage reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    Static,
    Dynamic,
    Gnss,
    Reference,
}

impl Role {
    const ALL: [Role; 4] = [Role::Static, Role::Dynamic, Role::Gnss, Role::Reference];

    /// `static`, `dynamic`, `gnss` or `reference`.
    pub fn name(self) -> &'static str {
        match self {
            Role::Static => "static",
            Role::Dynamic => "dynamic",
            Role::Gnss => "gnss",
            Role::Reference => "reference",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Role {
    type Err = ();

    fn from_str(s: &str) -> Result<Self, ()> {
        Role::ALL.into_iter().find(|r| r.name() == s).ok_or(())
    }
}

/// Why a stage failed; the variant decides the exit code (see `cli::EXIT_CODES`).
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum StageError {
    /// An input file is missing, unreadable or fails a check (exit 3).
    #[error(transparent)]
    Input(#[from] IoError),
    /// An analysis could not run on the data, or a filter diverged (exit 5): the message
    /// names the unit, drive or channel and the reason.
    #[error("{0}")]
    Analysis(String),
    /// The report could not be built or rendered (exit 4).
    #[error("report: {0}")]
    Report(String),
    /// An upstream result could not be read (exit 4).
    #[error(transparent)]
    Result(#[from] ResultError),
}

impl StageError {
    /// An analysis failure about `subject` (e.g. "unit `imu1`").
    pub(crate) fn analysis(subject: impl fmt::Display, e: impl fmt::Display) -> Self {
        StageError::Analysis(format!("{subject}: {e}"))
    }
}

/// Registers the kinds: `Variant { id fields } => module`, in execution order. Declares the
/// kind modules and generates [`StageId`] (one variant per kind, written `kind/field/…` on
/// the command line and in the lock file), [`Kind`] and the dispatch of planning and running
/// to the kind modules.
macro_rules! catalogue {
    ($( $(#[$doc:meta])* $variant:ident { $($field:ident : $ty:ty),* } => $module:ident, )*) => {
        $( pub(crate) mod $module; )*

        /// A stage instance: its kind and what it is about.
        #[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum StageId {
            $( $(#[$doc])* $variant { $($field: $ty),* }, )*
        }

        /// What a stage instance does.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum Kind {
            $( $(#[$doc])* $variant, )*
        }

        impl Kind {
            /// Every kind, in execution order.
            pub const ALL: &[Kind] = &[$(Kind::$variant),*];

            /// The name used in stage ids, the lock file and on the command line.
            pub fn name(self) -> &'static str {
                match self { $(Kind::$variant => $module::NAME,)* }
            }

            /// The algorithm version of the kind's code: bumping it invalidates cached results.
            pub fn version(self) -> u32 {
                match self { $(Kind::$variant => $module::VERSION,)* }
            }

            /// What a cluster job of this kind asks for by default.
            pub fn resources(self) -> Resources {
                match self { $(Kind::$variant => $module::RESOURCES,)* }
            }

            fn plan(self, b: &mut Planner<'_>, scope: Scope<'_>) {
                match self { $(Kind::$variant => $module::plan(b, scope),)* }
            }
        }

        impl StageId {
            /// The kind of this stage.
            pub fn kind(&self) -> Kind {
                match self { $(StageId::$variant { .. } => Kind::$variant,)* }
            }

            /// The fields after the kind in the text form.
            fn fields(&self) -> Vec<String> {
                match self { $(StageId::$variant { $($field),* } => vec![$($field.to_string()),*],)* }
            }

            /// The id of `kind` with the text fields `parts`, if they parse.
            fn from_parts(kind: Kind, parts: &[&str]) -> Option<StageId> {
                let mut it = parts.iter();
                let id = match kind {
                    $(Kind::$variant => StageId::$variant { $($field: it.next()?.parse().ok()?),* },)*
                };
                it.next().is_none().then_some(id)
            }

            fn execute(&self, ctx: &Ctx<'_>) -> Result<Outputs, StageError> {
                match self { $(StageId::$variant { $($field),* } => $module::run(ctx, $($field),*),)* }
            }
        }
    };
}

catalogue! {
    /// Estimate a unit's deterministic errors from its calibration run.
    Calibrate { unit: String } => calibrate,
    /// Read (or simulate) and check one source of a unit; its SI log is cached.
    Ingest { unit: String, role: Role } => ingest,
    /// ACF, Allan variance, wavelet variances and the contamination test of a static log.
    Characterise { unit: String } => characterise,
    /// GMWM over the model set and WIC ranking of one unit.
    Select { unit: String } => select,
    /// Models at given parameters against one unit's wavelet variance.
    Evaluate { unit: String } => evaluate,
    /// The multi-replicate GMWM fit of `[models] joint`.
    Joint {} => joint,
    /// The comparison of the units' selected models.
    Compare {} => compare,
    /// A drive's data, start (levelling, heading, rest gyro bias), increments and outages.
    Drive { drive: String } => drive,
    /// One filter variant on one drive, evaluated over the outages.
    Navigate { drive: String, filter: String } => navigate,
    /// Every filter variant on N realisations of a simulated drive (`[study]`).
    Study { drive: String } => study,
    /// The HTML/PDF report and its tables.
    Report {} => report,
}

impl fmt::Display for StageId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.kind().name())?;
        for field in self.fields() {
            write!(f, "/{field}")?;
        }
        Ok(())
    }
}

/// A text that is no stage id of this driftlab (e.g. in an old lock file).
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not a stage id")]
pub struct NotAStageId(String);

impl FromStr for StageId {
    type Err = NotAStageId;

    fn from_str(s: &str) -> Result<Self, NotAStageId> {
        let mut parts = s.split('/');
        let kind = parts.next().unwrap_or_default();
        let rest: Vec<&str> = parts.collect();
        Kind::ALL
            .iter()
            .find(|k| k.name() == kind)
            .and_then(|&k| StageId::from_parts(k, &rest))
            .ok_or_else(|| NotAStageId(s.to_owned()))
    }
}

/// The id of the ingest stage of source `role` of unit `unit`.
fn ingest_id(unit: &str, role: Role) -> StageId {
    StageId::Ingest {
        unit: unit.to_owned(),
        role,
    }
}

/// driftlab's catalogue of stage kinds, as the engine runs it.
pub struct Stages;

impl Catalogue for Stages {
    type Id = StageId;
    type Error = StageError;
    type Summary = RunSummary;

    fn plan(p: &Pipeline) -> Plan<StageId> {
        let mut b = Planner::new(p);
        for u in &p.units {
            for kind in Kind::ALL {
                kind.plan(&mut b, Scope::Unit(u));
            }
        }
        for kind in Kind::ALL {
            kind.plan(&mut b, Scope::Pipeline);
        }
        b.finish()
    }

    fn resources(id: &StageId) -> Resources {
        id.kind().resources()
    }

    fn run(ctx: &Ctx<'_>, id: &StageId) -> Result<Outputs, StageError> {
        id.execute(ctx)
    }

    fn summary(ctx: &Ctx<'_>) -> Result<(RunSummary, engine::Named), StageError> {
        let s = summary::summary(ctx)?;
        let files = summary::files(&s);
        Ok((s, files))
    }
}

#[cfg(test)]
mod tests;
