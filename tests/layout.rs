//! The architecture as a test: which folder of `src/` and of the core crate's
//! `crates/driftlab-core/src/` may import which (the table of the README's "Contributing"), no
//! two files of different folders importing each other, the engine knowing no stage and no
//! report, and the core's dependency graph free of the front ends' libraries. Imports are read from the source text: every
//! `crate::…` path outside comments and outside the `#[cfg(test)]` module at a file's end.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::support::repo;

/// Each top-level module of `src/` and its layer: a module may import modules of lower
/// layers and of its own folder; the numerics share one layer (they build on each other).
const LAYERS: &[(&str, u32)] = &[
    ("imu_log", 0),
    ("position_log", 0),
    ("calendar", 0),
    ("float_bytes", 0),
    ("static_str", 0),
    ("suggest", 0),
    ("atomic_write", 0),
    ("stochastic", 1),
    ("calibration", 1),
    ("nav", 1),
    ("sim", 1),
    ("io", 2),
    ("config", 3),
    ("display", 4),
    ("cache", 4),
    ("engine", 5),
    ("stages", 6),
    ("report", 7),
    ("cli", 8),
];

/// The one sanctioned upward import: the report stage renders the report document.
const EXCEPTIONS: &[(&str, &str)] = &[("src/stages/report.rs", "report")];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without comments and without its trailing test module.
fn code(text: &str) -> String {
    let end = text.find("#[cfg(test)]\nmod tests").unwrap_or(text.len());
    text[..end]
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every `crate::a::b…` path of `code`, braces expanded one level
/// (`crate::a::{b::C, d}` → `a::b::C`, `a::d`).
fn crate_paths(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + 7..];
        let end = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
            .unwrap_or(rest.len());
        let prefix: Vec<String> = rest[..end]
            .split("::")
            .filter(|s| !s.is_empty())
            .map(str::to_owned)
            .collect();
        if rest[end..].starts_with('{') {
            let close = rest[end..].find('}').map_or(rest.len(), |c| end + c);
            for item in rest[end + 1..close].split(',') {
                let mut path = prefix.clone();
                path.extend(item.trim().split("::").map(|s| s.trim().to_owned()));
                out.push(path);
            }
        } else {
            out.push(prefix);
        }
    }
    out
}

/// The file a module path resolves to: the longest prefix naming a file or folder module.
fn resolve(src: &Path, path: &[String]) -> Option<PathBuf> {
    for n in (1..=path.len()).rev() {
        let rel: PathBuf = path[..n].iter().collect();
        for candidate in [
            src.join(&rel).with_extension("rs"),
            src.join(&rel).join("mod.rs"),
        ] {
            if candidate.is_file() {
                return Some(candidate);
            }
        }
    }
    None
}

/// The top-level module of a file of `src/`.
fn top(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_owned()
}

#[test]
fn folders_import_only_lower_layers_and_no_two_files_import_each_other() {
    for root in ["src", "crates/driftlab-core/src"] {
        check_layers(&repo().join(root));
    }
}

/// The layer rule within one crate whose source root is `src` (a `crate::` path into
/// another crate's module resolves to no file there and is not checked).
fn check_layers(src: &Path) {
    let src = src.to_path_buf();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let layer: BTreeMap<&str, u32> = LAYERS.iter().copied().collect();
    let mut imports: BTreeMap<PathBuf, BTreeSet<PathBuf>> = BTreeMap::new();
    let mut violations = Vec::new();
    for file in &files {
        let name = file.strip_prefix(repo()).unwrap().display().to_string();
        let from = top(&src, file);
        if ["main", "lib", "test_data"].contains(&from.as_str()) {
            continue;
        }
        let Some(&from_layer) = layer.get(from.as_str()) else {
            violations.push(format!("{name}: module `{from}` has no layer in LAYERS"));
            continue;
        };
        let text = std::fs::read_to_string(file).unwrap();
        for path in crate_paths(&code(&text)) {
            let Some(target) = resolve(&src, &path) else {
                continue;
            };
            let to = top(&src, &target);
            if to == from {
                continue;
            }
            imports
                .entry(file.clone())
                .or_default()
                .insert(target.clone());
            let allowed = to == "test_data"
                || layer.get(to.as_str()).is_some_and(|&l| l <= from_layer)
                || EXCEPTIONS.contains(&(name.as_str(), to.as_str()));
            if !allowed {
                violations.push(format!("{name} imports crate::{}", path.join("::")));
            }
        }
    }
    for (a, targets) in &imports {
        for b in targets {
            if imports.get(b).is_some_and(|t| t.contains(a)) {
                violations.push(format!(
                    "{} and {} import each other",
                    a.display(),
                    b.display()
                ));
            }
        }
    }
    violations.sort();
    violations.dedup();
    assert!(violations.is_empty(), "{}", violations.join("\n"));
}

#[test]
fn the_engine_knows_no_stage_and_the_report_no_engine() {
    let src = repo().join("src");
    let grep = |dir: &str, needles: &[&str]| -> Vec<String> {
        let mut files = Vec::new();
        rust_files(&src.join(dir), &mut files);
        files
            .iter()
            .flat_map(|f| {
                let text = std::fs::read_to_string(f).unwrap();
                let hits: Vec<String> = text
                    .lines()
                    .enumerate()
                    .filter(|(_, l)| needles.iter().any(|n| l.contains(n)))
                    .map(|(i, l)| format!("{}:{}: {l}", f.display(), i + 1))
                    .collect();
                hits
            })
            .collect()
    };
    assert_eq!(
        grep("report", &["crate::run", "crate::engine"]),
        Vec::<String>::new()
    );
    assert_eq!(
        grep("engine", &["crate::report", "crate::stages::"]),
        Vec::<String>::new()
    );
}

/// The numerics core builds without the front ends' libraries (what keeps the Python
/// package's cold build short): `cargo tree -p driftlab-core -e normal` names none of them.
#[test]
fn the_core_depends_on_no_front_end_library() {
    let out = std::process::Command::new(env!("CARGO"))
        .args([
            "tree",
            "--locked",
            "--offline",
            "-p",
            "driftlab-core",
            "-e",
            "normal",
            "--prefix",
            "none",
        ])
        .current_dir(repo())
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tree = String::from_utf8_lossy(&out.stdout);
    let crates: BTreeSet<&str> = tree.lines().filter_map(|l| l.split(' ').next()).collect();
    assert!(
        crates.contains("driftlab-core") && crates.contains("nalgebra"),
        "{tree}"
    );
    for banned in [
        "polars",
        "typst",
        "plotters",
        "minijinja",
        "clap",
        "miette",
        "driftlab",
    ] {
        let hits: Vec<&&str> = crates
            .iter()
            .filter(|c| c.starts_with(banned) && **c != "driftlab-core")
            .collect();
        assert!(hits.is_empty(), "driftlab-core depends on {hits:?}");
    }
}

#[test]
fn the_checker_reads_grouped_imports() {
    let paths = crate_paths("use crate::nav::{ekf::Ekf, earth};\nlet x = crate::sim::rng(1);");
    assert_eq!(
        paths,
        [
            vec!["nav", "ekf", "Ekf"],
            vec!["nav", "earth"],
            vec!["sim", "rng"]
        ]
    );
    assert_eq!(
        code("use a; // crate::x\n#[cfg(test)]\nmod tests { crate::y }"),
        "use a; "
    );
}
