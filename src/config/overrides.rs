//! `--set key.path=value`: command-line overrides of pipeline keys, applied to the parsed TOML
//! document before validation. Tables are walked by key; in an array of tables (`[[unit]]`) a
//! segment selects the element with that `id`, or by index. The value is TOML (`100`,
//! `"deg/s"`, `[1, 2]`), or else taken as a string.

use toml::{Table, Value};

/// Why an override cannot be applied.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum OverrideError {
    #[error("`--set {0}`: expected KEY=VALUE, e.g. `--set models.set=paper-44`")]
    Syntax(String),
    #[error("`--set {given}`: `{segment}` is not a table in the pipeline (it holds {found})")]
    NotATable {
        given: String,
        segment: String,
        found: &'static str,
    },
    #[error(
        "`--set {given}`: no element `{segment}` in the array `{array}` (give an `id` or an index)"
    )]
    NoElement {
        given: String,
        segment: String,
        array: String,
    },
}

/// The pipeline text with `overrides` applied, re-serialised (so that the validator's
/// messages point into the text that was checked).
///
/// # Errors
/// [`OverrideError`]; a document that is not TOML is returned unchanged for the validator
/// to report.
pub fn apply(text: &str, overrides: &[String]) -> Result<String, OverrideError> {
    if overrides.is_empty() {
        return Ok(text.to_owned());
    }
    let Ok(mut doc) = text.parse::<Table>() else {
        return Ok(text.to_owned());
    };
    for o in overrides {
        let (key, raw) = o
            .split_once('=')
            .filter(|(k, _)| !k.trim().is_empty())
            .ok_or_else(|| OverrideError::Syntax(o.clone()))?;
        let value = format!("v = {raw}")
            .parse::<Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| Value::String(raw.to_owned()));
        set(&mut doc, key.trim(), value, o)?;
    }
    Ok(toml::to_string(&doc).expect("a TOML table serialises"))
}

fn set(doc: &mut Table, key: &str, value: Value, given: &str) -> Result<(), OverrideError> {
    let segments: Vec<&str> = key.split('.').collect();
    let mut table = doc;
    let mut i = 0;
    while i + 1 < segments.len() {
        let segment = segments[i];
        let entry = table
            .entry(segment.to_owned())
            .or_insert_with(|| Value::Table(Table::new()));
        let found = entry.type_str();
        table = match entry {
            Value::Table(t) => t,
            // An array of tables: the next segment picks the element, and a key must follow.
            Value::Array(items) if i + 2 < segments.len() => {
                i += 1;
                let pick = segments[i];
                let index = items
                    .iter()
                    .position(|it| it.get("id").and_then(Value::as_str) == Some(pick))
                    .or_else(|| pick.parse::<usize>().ok().filter(|&k| k < items.len()));
                match index.map(|k| &mut items[k]) {
                    Some(Value::Table(t)) => t,
                    _ => {
                        return Err(OverrideError::NoElement {
                            given: given.to_owned(),
                            segment: pick.to_owned(),
                            array: segment.to_owned(),
                        });
                    }
                }
            }
            _ => {
                return Err(OverrideError::NotATable {
                    given: given.to_owned(),
                    segment: segment.to_owned(),
                    found,
                });
            }
        };
        i += 1;
    }
    table.insert(segments[i].to_owned(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: &str = "[pipeline]\nname = \"p\"\n[[unit]]\nid = \"imu1\"\n[unit.static]\nrate_hz = 100\n[[unit]]\nid = \"imu2\"\n";

    fn parsed(text: &str) -> Table {
        text.parse().unwrap()
    }

    #[test]
    fn keys_values_and_units_by_id_or_index() {
        let out = apply(
            P,
            &[
                "unit.imu1.static.rate_hz=200".into(),
                "unit.1.label=second".into(),
                "models.set=\"paper-44\"".into(),
                "analysis.acf.enabled=false".into(),
            ],
        )
        .unwrap();
        let t = parsed(&out);
        let units = t["unit"].as_array().unwrap();
        assert_eq!(units[0]["static"]["rate_hz"].as_integer(), Some(200));
        // A bare word is a string.
        assert_eq!(units[1]["label"].as_str(), Some("second"));
        assert_eq!(t["models"]["set"].as_str(), Some("paper-44"));
        assert_eq!(t["analysis"]["acf"]["enabled"].as_bool(), Some(false));
        assert_eq!(t["pipeline"]["name"].as_str(), Some("p"));
    }

    #[test]
    fn mistakes_are_named() {
        assert_eq!(
            apply(P, &["nokey".into()]),
            Err(OverrideError::Syntax("nokey".into()))
        );
        let e = apply(P, &["pipeline.name.x=1".into()]).unwrap_err();
        assert!(e.to_string().contains("`name` is not a table"), "{e}");
        let e = apply(P, &["unit.imu9.static.rate_hz=1".into()]).unwrap_err();
        assert!(
            e.to_string()
                .contains("no element `imu9` in the array `unit`"),
            "{e}"
        );
        // Nothing to apply: the text is untouched.
        assert_eq!(apply(P, &[]).unwrap(), P);
    }
}
