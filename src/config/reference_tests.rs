//! The README's pipeline reference checked against the schema: in every table of every
//! shipped pipeline, an unknown key makes the validator list the keys allowed there; each of
//! them must be documented in the README's "Pipeline reference" section.

use std::collections::BTreeSet;
use std::path::Path;

use super::{ConfigError, LoadOptions, load, parse};

const README: &str = include_str!("../../README.md");
const PROBE: &str = "zzz_probe_key";

/// The README text from "## Pipeline reference" to the next `## ` heading.
fn reference() -> &'static str {
    let start = README
        .find("## Pipeline reference")
        .expect("the README has a pipeline reference");
    let rest = &README[start + 3..];
    let end = rest.find("\n## ").map_or(rest.len(), |i| i);
    &rest[..end]
}

/// The keys the validator allows in the table the probe was put in.
fn allowed(e: ConfigError) -> Vec<String> {
    let ConfigError::Invalid { diagnostics, .. } = e else {
        panic!("not a validation error: {e:?}");
    };
    let d = diagnostics
        .iter()
        .find(|d| d.message.contains(PROBE))
        .unwrap_or_else(|| panic!("the probe was not reported: {diagnostics:?}"));
    let help = d
        .help
        .as_deref()
        .expect("an unknown key lists what is allowed");
    let list = help
        .strip_prefix("allowed here: ")
        .unwrap_or_else(|| panic!("unexpected help `{help}`"));
    list.split(", ")
        .map(|k| k.trim_matches('`').to_owned())
        .collect()
}

#[test]
fn every_key_the_schema_allows_is_in_the_readme_reference() {
    let doc = reference();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let mut keys = BTreeSet::new();
    let mut tables = 0;
    for file in files {
        // Pipelines whose data is absent (no ../shared/data) are skipped.
        if let Err(e) = load(&file, &LoadOptions::default()) {
            assert!(
                !crate::test_data::data_required(),
                "{} does not validate: {e:?}",
                file.display()
            );
            eprintln!("skipping {}: it does not validate here", file.display());
            continue;
        }
        let text = std::fs::read_to_string(&file).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            let header = line.trim_start();
            if !header.starts_with('[') {
                continue;
            }
            let mut probed = lines.clone();
            let probe = format!("{PROBE} = 1");
            probed.insert(i + 1, &probe);
            let err = parse(
                &probed.join("\n"),
                "probe.toml",
                file.parent().unwrap(),
                &LoadOptions::default(),
            )
            .expect_err("an unknown key is an error");
            for k in allowed(err) {
                keys.insert((header.to_owned(), k));
            }
            tables += 1;
        }
    }
    assert!(tables >= 10, "only {tables} tables probed");
    let missing: Vec<String> = keys
        .iter()
        .filter(|(_, k)| {
            // As a key (`k = …`, `` `k` ``) or a table (`[….k]`, `[k]`, `[[….k]]`, `[k.…]`).
            let forms = [
                format!("{k} ="),
                format!("`{k}`"),
                format!(".{k}]"),
                format!("[{k}]"),
                format!("[{k}."),
            ];
            !forms.iter().any(|f| doc.contains(f.as_str()))
        })
        .map(|(t, k)| format!("{k} (in {t})"))
        .collect();
    assert!(
        missing.is_empty(),
        "keys the schema allows but the README's pipeline reference does not document: {missing:?}"
    );
}
