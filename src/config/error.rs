//! Errors of the pipeline file, rendered by the binary with miette as labelled snippets of the
//! TOML source (file, line, column, what was expected, and a suggestion).

use std::ops::Range;
use std::path::PathBuf;
use std::sync::Arc;

use miette::{Diagnostic, NamedSource, SourceSpan};

/// One located mistake in a pipeline file.
#[derive(Debug, thiserror::Error, Diagnostic)]
#[error("{message}")]
pub struct ConfigDiagnostic {
    pub message: String,
    #[source_code]
    pub source_code: NamedSource<Arc<String>>,
    #[label("{label}")]
    pub span: Option<SourceSpan>,
    pub label: String,
    #[help]
    pub help: Option<String>,
    /// 1-based line and column of the span start, for plain-text consumers.
    pub line_col: Option<(usize, usize)>,
}

/// Why a pipeline file could not be used.
#[derive(Debug, thiserror::Error, Diagnostic)]
pub enum ConfigError {
    /// The file itself could not be read (exit code 2).
    #[error("cannot read pipeline file `{path}`: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A `--set` override cannot be applied (exit code 2).
    #[error(transparent)]
    Override(#[from] crate::config::overrides::OverrideError),
    /// The file was read but has mistakes (exit code 1); every one found is listed.
    #[error("pipeline `{path}` has {} error{}", diagnostics.len(), if diagnostics.len() == 1 { "" } else { "s" })]
    Invalid {
        path: PathBuf,
        #[related]
        diagnostics: Vec<ConfigDiagnostic>,
    },
}

/// Collects diagnostics against one source text.
pub(crate) struct Diagnostics {
    source: Arc<String>,
    name: String,
    pub(crate) items: Vec<ConfigDiagnostic>,
}

impl Diagnostics {
    pub(crate) fn new(name: &str, source: Arc<String>) -> Self {
        Diagnostics {
            source,
            name: name.to_owned(),
            items: Vec::new(),
        }
    }

    /// Record a mistake at `span` (byte range in the source).
    pub(crate) fn error(
        &mut self,
        span: Option<Range<usize>>,
        message: impl Into<String>,
        label: impl Into<String>,
        help: Option<String>,
    ) {
        let line_col = span.as_ref().map(|s| line_col(&self.source, s.start));
        self.items.push(ConfigDiagnostic {
            message: message.into(),
            source_code: NamedSource::new(self.name.clone(), self.source.clone()),
            span: span.map(|s| SourceSpan::from(s.start..s.end.max(s.start))),
            label: label.into(),
            help,
            line_col,
        });
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// 1-based (line, column) of a byte offset; columns count characters.
pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based() {
        let t = "ab\ncde\nf";
        assert_eq!(line_col(t, 0), (1, 1));
        assert_eq!(line_col(t, 4), (2, 2));
        assert_eq!(line_col(t, 7), (3, 1));
    }
}
