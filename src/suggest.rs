//! "Did you mean …?": the closest of a few candidate words to a misspelt one (strsim's
//! Levenshtein distance), for messages about pipeline keys, units, values and file columns.

/// Returns the candidate closest to `word`, for "did you mean …?" messages.
///
/// A candidate equal to `word` ignoring case wins. Otherwise the candidate with
/// the smallest Levenshtein distance (in characters) is returned if that
/// distance is at most 2 — or at most a third of `word`'s length for long
/// words — and smaller than `word`'s length (so `x` does not suggest `g`).
/// Ties go to the earliest candidate.
///
/// Used for unknown unit names, TOML keys (e.g. `rate_hzz` → `rate_hz`), enum values and
/// file columns.
pub(crate) fn suggest<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    let lower = word.to_lowercase();
    if let Some(c) = candidates.iter().find(|c| c.to_lowercase() == lower) {
        return Some(c);
    }
    let len = word.chars().count();
    let limit = (len / 3).max(2);
    candidates
        .iter()
        .map(|c| (strsim::levenshtein(word, c), *c))
        .filter(|&(d, _)| d <= limit && d < len)
        .min_by_key(|&(d, _)| d)
        .map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggest_rules() {
        let keys = ["rate_hz", "seed", "correlation_time"];
        assert_eq!(suggest("rate_hzz", &keys), Some("rate_hz"));
        assert_eq!(suggest("SEED", &keys), Some("seed"));
        // 3 edits in a 13-character word: allowed (13 / 3 = 4).
        assert_eq!(suggest("corelatin_tme", &keys), Some("correlation_time"));
        // 3 edits from `seed` in a 4-character word: too far.
        assert_eq!(suggest("abcd", &keys), None);
        assert_eq!(suggest("x", &["g", "s"]), None);
        assert_eq!(suggest("G", &["g"]), Some("g"));
        assert_eq!(suggest("", &["g"]), None);
    }
}
