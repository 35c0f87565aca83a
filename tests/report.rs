//! The report: the demo pipeline's HTML in headless Chromium (rendered, every caption in the
//! DOM, nothing fetched), its PDF read back with poppler-utils, and a snapshot of the report
//! model of a small simulated pipeline. The browser and PDF tests skip with a message when
//! `chromium` / `pdftotext` are not installed (CI installs them).

use std::path::Path;
use std::process::Command;

use crate::support::{driftlab, run_pipeline, texts};

/// Whether `tool` is on the PATH; prints why the test skips when not.
fn have(tool: &str, test: &str) -> bool {
    let found = Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        crate::support::skip_without(tool, test);
    }
    found
}

fn report_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

/// Every "Table n. caption" / "Figure n. caption" of a report model.
fn captions(report: &serde_json::Value) -> Vec<String> {
    let mut out = Vec::new();
    for s in report["sections"].as_array().unwrap() {
        for b in s["blocks"].as_array().unwrap() {
            let kind = match b["kind"].as_str().unwrap() {
                "table" => "Table",
                "figure" => "Figure",
                _ => continue,
            };
            out.push(format!(
                "{kind} {}. {}",
                b["number"],
                b["caption"].as_str().unwrap()
            ));
        }
    }
    out
}

/// Whitespace runs → one space (text extracted from layouts breaks lines anywhere).
fn squash(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Decode HTML's character references of the five escaped characters.
fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&#x27;", "'")
        .replace("&#x2f;", "/")
        .replace("&amp;", "&")
}

/// The text of markup: every `<…>` removed (each replaced by a space).
fn strip_tags(html: &str) -> String {
    let mut out = String::with_capacity(html.len());
    let mut in_tag = false;
    for c in html.chars() {
        match (in_tag, c) {
            (false, '<') => in_tag = true,
            (true, '>') => {
                in_tag = false;
                out.push(' ');
            }
            (false, c) => out.push(c),
            (true, _) => {}
        }
    }
    out
}

/// Headless Chromium with no network services and every host unresolvable.
fn chromium(profile: &Path, args: &[&str]) -> std::process::Output {
    Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--host-resolver-rules=MAP * ~NOTFOUND",
            &format!("--user-data-dir={}", profile.display()),
        ])
        .args(args)
        .output()
        .expect("chromium runs")
}

#[test]
fn demo_html_renders_in_headless_chromium_with_every_caption_and_no_external_resource() {
    let test = "the Chromium report test";
    if !have("chromium", test) {
        return;
    }
    let (_, out) = run_pipeline("demo.toml");
    let html_path = out.path().join("report.html");
    let html = std::fs::read_to_string(&html_path).unwrap();
    let report = report_json(out.path());
    // No external resource: no src/href/url() that leaves the page.
    for pattern in [
        "src=\"http",
        "href=\"http",
        "src='http",
        "href='http",
        "url(http",
        "@import",
        "src=\"//",
        "href=\"//",
    ] {
        assert!(!html.contains(pattern), "the HTML references `{pattern}…`");
    }
    let url = format!("file://{}", html_path.display());
    let profile = tempfile::tempdir().unwrap();
    let dom = chromium(profile.path(), &["--dump-dom", &url]);
    assert!(
        dom.status.success(),
        "{}",
        String::from_utf8_lossy(&dom.stderr)
    );
    let dom = String::from_utf8_lossy(&dom.stdout).into_owned();
    // The script ran (it adds no text, so check the page's end made it into the DOM).
    assert!(dom.contains("id=\"provenance\""), "the DOM is incomplete");
    let dom = squash(&unescape(&strip_tags(&dom)));
    // Every caption is there.
    let caps = captions(&report);
    assert!(caps.len() >= 20, "only {} captions", caps.len());
    for c in &caps {
        assert!(
            dom.contains(&squash(c)),
            "caption missing from the DOM: {c}"
        );
    }
    // The selected models are named in the page.
    for s in report["sections"][0]["blocks"].as_array().unwrap() {
        if s["kind"] == "note" {
            assert!(dom.contains(&squash(s["text"].as_str().unwrap())));
        }
    }
    // A screenshot that is not blank: many distinct colours, not one.
    let png_path = profile.path().join("shot.png");
    let shot = chromium(
        tempfile::tempdir().unwrap().path(),
        &[
            &format!("--screenshot={}", png_path.display()),
            "--window-size=1000,2400",
            &url,
        ],
    );
    assert!(
        shot.status.success(),
        "{}",
        String::from_utf8_lossy(&shot.stderr)
    );
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&png_path).unwrap(),
    ));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let bytes = &buf[..info.buffer_size()];
    let px = info.color_type.samples();
    let mut colours: Vec<&[u8]> = bytes.chunks(px).collect();
    colours.sort_unstable();
    colours.dedup();
    assert_eq!((info.width, info.height), (1000, 2400));
    assert!(
        colours.len() > 50,
        "a blank screenshot: {} colours",
        colours.len()
    );
}

#[test]
fn demo_pdf_has_its_pages_captions_and_selected_models() {
    let test = "the PDF report test";
    if !have("pdftotext", test) || !have("pdfinfo", test) {
        return;
    }
    let (_, out) = run_pipeline("demo.toml");
    let pdf = out.path().join("report.pdf");
    let bytes = std::fs::read(&pdf).unwrap();
    assert!(bytes.starts_with(b"%PDF-"));
    let info = Command::new("pdfinfo").arg(&pdf).output().unwrap();
    let info = String::from_utf8_lossy(&info.stdout).into_owned();
    let pages: usize = info
        .lines()
        .find_map(|l| l.strip_prefix("Pages:"))
        .expect("pdfinfo prints the page count")
        .trim()
        .parse()
        .unwrap();
    let report = report_json(out.path());
    let caps = captions(&report);
    // At least a page per 3 figures (they are full-width), at most two per caption.
    let figures = caps.iter().filter(|c| c.starts_with("Figure")).count();
    assert!(
        pages >= figures / 3 && pages <= 2 * caps.len(),
        "{pages} pages for {} captions",
        caps.len()
    );
    let text = Command::new("pdftotext")
        .args(["-enc", "UTF-8"])
        .arg(&pdf)
        .arg("-")
        .output()
        .unwrap();
    assert!(text.status.success());
    let text = squash(&String::from_utf8_lossy(&text.stdout));
    for c in &caps {
        assert!(
            text.contains(&squash(c)),
            "caption missing from the PDF text: {c}"
        );
    }
    // The embedded fonts, not the system's, are in the file.
    let fonts = Command::new("pdffonts").arg(&pdf).output().unwrap();
    let fonts = String::from_utf8_lossy(&fonts.stdout).into_owned();
    assert!(fonts.contains("LibertinusSerif"), "{fonts}");
    // Columns: name, type…, encoding, emb, sub, uni, object, ID.
    let embedded = |l: &str| {
        let t: Vec<&str> = l.split_whitespace().collect();
        t.len() >= 7 && t[t.len() - 5] == "yes"
    };
    assert!(
        fonts.lines().skip(2).all(embedded),
        "a font is not embedded:\n{fonts}"
    );
    // The selected structure of each sensor type, as the run summary names it.
    let summary = std::fs::read_to_string(out.path().join("summary.txt")).unwrap();
    let mut named = 0;
    for line in summary.lines() {
        if let Some((_, rest)) = line.split_once(" → ") {
            let model = rest.split_whitespace().next().unwrap();
            assert!(
                text.contains(&format!("selected {model}")),
                "{model} not in the PDF"
            );
            named += 1;
        }
    }
    assert_eq!(named, 2, "one selected model per sensor type:\n{summary}");
}

/// The numbers of a JSON array.
fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The outage index of every point of a JSON array (`null` → `None`).
fn memberships(v: &serde_json::Value) -> Vec<Option<u64>> {
    v.as_array().unwrap().iter().map(|x| x.as_u64()).collect()
}

#[test]
fn demo_navigation_figures_come_from_thinned_series_that_keep_every_outage_maximum() {
    let (summary, out) = run_pipeline("demo.toml");
    let drive = &summary["navigation"][0];
    let windows: Vec<(f64, f64)> = drive["windows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| (w["start_s"].as_f64().unwrap(), w["end_s"].as_f64().unwrap()))
        .collect();
    assert_eq!(windows.len(), 3);
    // The reference track: at most 2000 points from (0, 0); along each outage its length
    // matches the distance the evaluation measured on the geodetic reference.
    let track = &drive["track"];
    let (tt, north, east) = (
        numbers(&track["time_s"]),
        numbers(&track["north_m"]),
        numbers(&track["east_m"]),
    );
    let outage = memberships(&track["outage"]);
    assert!(tt.len() <= 2000 && tt.len() > 1000, "{} points", tt.len());
    assert_eq!((north[0], east[0]), (0.0, 0.0));
    let variants = drive["variants"].as_array().unwrap();
    for m in variants[0]["outages"].as_array().unwrap() {
        let k = m["index"].as_u64().unwrap();
        let idx: Vec<usize> = (0..tt.len()).filter(|&i| outage[i] == Some(k)).collect();
        let from = idx[0] - 1;
        let length: f64 = (from..*idx.last().unwrap())
            .map(|i| (north[i + 1] - north[i]).hypot(east[i + 1] - east[i]))
            .sum();
        let d = m["distance_m"].as_f64().unwrap();
        assert!(
            (length - d).abs() < 0.01 * d + 0.5,
            "outage {k}: {length} m vs {d} m"
        );
    }
    for v in variants {
        let name = v["name"].as_str().unwrap();
        let e = &v["error"];
        let (t, h, o) = (
            numbers(&e["time_s"]),
            numbers(&e["horizontal_m"]),
            memberships(&e["outage"]),
        );
        assert!(
            t.len() <= 2000 && t.len() > 1000,
            "{name}: {} points",
            t.len()
        );
        let sol_t = numbers(&v["outage_track"]["time_s"]);
        assert!(sol_t.len() <= 2000, "{name}: {}", sol_t.len());
        for m in v["outages"].as_array().unwrap() {
            let k = m["index"].as_u64().unwrap();
            let (a, b) = windows[k as usize];
            let inside: Vec<usize> = (0..t.len()).filter(|&i| o[i] == Some(k)).collect();
            assert!(inside.iter().all(|&i| t[i] > a && t[i] <= b), "{name} {k}");
            // Table 6's maximum and the error at the outage's end are points of the curve.
            let peak = inside
                .iter()
                .copied()
                .max_by(|&i, &j| h[i].total_cmp(&h[j]));
            let peak = peak.unwrap();
            assert_eq!(
                h[peak],
                m["max_horizontal_m"].as_f64().unwrap(),
                "{name} {k}"
            );
            let end = m["end_time_s"].as_f64().unwrap();
            let last = *inside.last().unwrap();
            assert_eq!(t[last], end, "{name} {k}");
            assert_eq!(h[last], m["end_horizontal_m"].as_f64().unwrap());
            // The solution's track during the outage holds the epoch of largest error.
            assert!(sol_t.contains(&t[peak]), "{name} {k}");
        }
    }
    // Both figures are in the report, with units on their axes.
    let report = report_json(out.path());
    let figure = |slug: &str| {
        report["sections"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|s| s["blocks"].as_array().unwrap())
            .find(|b| b["slug"] == slug)
            .unwrap_or_else(|| panic!("no figure {slug}"))
            .clone()
    };
    let trajectory = figure("sim-mems-trajectory");
    let svg = trajectory["svg"].as_str().unwrap();
    assert!(svg.contains("east of the start [m]") && svg.contains("north of the start [m]"));
    assert!(svg.contains("reference in outages"));
    let error = figure("sim-mems-horizontal-error");
    assert!(error["caption"].as_str().unwrap().contains("Fig. 15"));
    let svg = error["svg"].as_str().unwrap();
    assert!(
        svg.contains("time since the filter start [s]") && svg.contains("horizontal error [m]")
    );
    for v in variants {
        assert!(svg.contains(v["name"].as_str().unwrap()));
    }
}

/// A small simulated pipeline: one gyro axis with known white noise and random walk.
const SMALL: &str = r#"
[pipeline]
name = "small"
title = "Small: one simulated gyro axis"

[[unit]]
id = "g"
[unit.static.simulate]
rate_hz = 100
samples = 65536
seed = 11
[unit.static.simulate.gyro_x]
wn = "3 deg/√h"
rw = "30 deg/h/√h"

[models]
models = ["WN", "WN+RW", "GM+WN+RW"]

[report]
formats = ["html"]
"#;

/// Replace volatile values (run date, tool version, temporary paths, SVG text) by markers.
fn redact(v: &mut serde_json::Value) {
    v["run"]["date_utc"] = "[date]".into();
    v["run"]["tool_version"] = "[version]".into();
    v["provenance"]["pipeline_file"] = "[path]".into();
    v["provenance"]["command"] = "[command]".into();
    // Stages: each with its 64-hex-digit blake3 cache key and when it was computed.
    for s in v["provenance"]["stages"].as_array_mut().unwrap() {
        let hex = s["key"].as_str().unwrap();
        assert!(hex.len() == 64 && hex.bytes().all(|b| b.is_ascii_hexdigit()));
        assert!(s["status"].as_str().unwrap().starts_with("computed 20"));
        s["key"] = "[key]".into();
        s["status"] = "[status]".into();
    }
    for s in v["sections"].as_array_mut().unwrap() {
        for b in s["blocks"].as_array_mut().unwrap() {
            if b["kind"] == "figure" {
                let svg = b["svg"].as_str().unwrap();
                assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
                b["svg"] = "[svg]".into();
            }
        }
    }
}

#[test]
fn small_pipeline_report_model_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("small.toml");
    std::fs::write(&file, SMALL).unwrap();
    let out = dir.path().join("out");
    let o = driftlab(
        dir.path(),
        &["run", file.to_str().unwrap(), "-o", out.to_str().unwrap()],
    );
    let (stdout, stderr) = texts(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let mut report = report_json(&out);
    // The provenance names the pipeline's hash and the command that reproduces the run.
    assert_eq!(
        report["provenance"]["pipeline_blake3"],
        blake3_hex(SMALL.as_bytes())
    );
    assert_eq!(
        report["provenance"]["command"],
        format!("driftlab run {} --output {}", file.display(), out.display())
    );
    // The Allan white noise of the simulated 3 deg/√h, read back within 10 %.
    let allan = report["sections"][0]["blocks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|b| b["slug"] == "g-allan-gyro")
        .expect("the Allan table");
    assert_eq!(allan["columns"][1]["unit"], "deg/√h");
    let n = allan["rows"][0][1]["value"].as_f64().unwrap();
    assert!((n / 3.0 - 1.0).abs() < 0.1, "N = {n} deg/√h");
    // Every table is also a CSV whose header carries the units.
    let csv = std::fs::read_to_string(
        out.join("tables")
            .join(format!("{}-g-allan-gyro.csv", allan["number"])),
    )
    .unwrap();
    assert!(csv.starts_with("axis,white noise N [deg/√h],"), "{csv}");
    assert!(out.join("report.html").is_file() && !out.join("report.pdf").exists());
    redact(&mut report);
    insta::assert_json_snapshot!("small_report", report);
}

/// blake3 hex of `bytes`.
fn blake3_hex(bytes: &[u8]) -> String {
    blake3::hash(bytes).to_hex().to_string()
}
