//! Snapshots of the rendered message of each kind of pipeline mistake (`driftlab check`):
//! what a user reads — file, line, column, the expected type or the allowed values, and a
//! suggestion. Temporary paths are redacted.

use crate::support::{driftlab, texts};

/// A valid base: one simulated unit, a model set and one filter on a simulated drive.
const BASE: &str = r#"[pipeline]
name = "e"
[[unit]]
id = "imu1"
[unit.static.simulate]
rate_hz = 100
duration_s = 600
gyro = { wn = "2 deg/√h" }
accel = { wn = "0.2 m/s/√h" }
[models]
set = "paper-44"
[trajectory]
profile = "straight-with-turns"
duration_s = 600
imu_rate_hz = 100
gnss_rate_hz = 1
[filter.standard]
errors = "acf"
[outages]
windows_s = [[300, 330]]
"#;

/// `check` the base with `from` replaced by `to`; (exit code, redacted stderr).
fn check_with(from: &str, to: &str) -> (i32, String) {
    assert!(BASE.contains(from), "{from:?} not in the base");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("p.toml"), BASE.replacen(from, to, 1)).unwrap();
    let o = driftlab(dir.path(), &["check", "p.toml"]);
    let (_, err) = texts(&o);
    let shown = err.replace(&dir.path().display().to_string(), "[dir]");
    (o.status.code().unwrap(), shown)
}

#[test]
fn the_base_is_valid() {
    assert_eq!(check_with("name", "name").0, 0);
}

macro_rules! mistake {
    ($name:ident, $from:expr, $to:expr) => {
        #[test]
        fn $name() {
            let (code, err) = check_with($from, $to);
            assert_eq!(code, 1, "{err}");
            insta::assert_snapshot!(err);
        }
    };
}

mistake!(unknown_key, "rate_hz = 100", "rate_hzz = 100");
mistake!(
    wrong_type,
    "duration_s = 600\ngyro",
    "duration_s = \"long\"\ngyro"
);
mistake!(bad_unit_string, "2 deg/√h", "2 dgr/√h");
mistake!(unit_of_the_wrong_dimension, "0.2 m/s/√h", "0.2 deg/√h");
mistake!(
    bad_model_string,
    "set = \"paper-44\"",
    "models = [\"3GM+WN+XX\"]"
);
mistake!(unknown_model_preset, "paper-44", "paper44");
mistake!(outage_outside_the_data, "[[300, 330]]", "[[590, 660]]");
mistake!(
    missing_file,
    "[unit.static.simulate]\nrate_hz = 100\nduration_s = 600\ngyro = { wn = \"2 deg/√h\" }\naccel = { wn = \"0.2 m/s/√h\" }",
    "[unit.static]\npath = \"imu1.csv\"\nrate_hz = 100\ngyro = { columns = [\"gx\", \"gy\", \"gz\"], unit = \"deg/s\" }"
);
mistake!(
    dangling_reference,
    "errors = \"acf\"",
    "errors = \"acf\"\nmodels_from = \"imu2\""
);
mistake!(unknown_enum_value, "errors = \"acf\"", "errors = \"acff\"");
