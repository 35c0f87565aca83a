//! Deserialising `&'static str` fields (catalogue names and symbols, SI unit texts) of
//! results read back from the cache: each distinct text is interned once for the life of
//! the process, so a run that reads many cached results holds one copy of each name.

use std::collections::BTreeSet;
use std::sync::Mutex;

use serde::{Deserialize, Deserializer};

/// `&'static str` under another name: serde's derive borrows fields spelled `&str` from
/// the input, which a result read from a cache file cannot; fields of this type use
/// [`deserialize`] instead.
pub type StaticStr = &'static str;

static INTERNED: Mutex<BTreeSet<&'static str>> = Mutex::new(BTreeSet::new());

/// The interned copy of `s` (allocated on its first use only).
pub(crate) fn intern(s: &str) -> &'static str {
    let mut set = INTERNED.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(&known) = set.get(s) {
        return known;
    }
    let leaked: &'static str = Box::leak(s.to_owned().into_boxed_str());
    set.insert(leaked);
    leaked
}

/// `#[serde(deserialize_with = "crate::static_str::deserialize")]` on a `&'static str` field.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<&'static str, D::Error> {
    let s = String::deserialize(d)?;
    Ok(intern(&s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_texts_share_one_copy() {
        let a = intern(&String::from("noise density"));
        let b = intern(&String::from("noise density"));
        assert_eq!(a, "noise density");
        assert!(std::ptr::eq(a, b));
        assert_ne!(intern("β"), a);
    }
}
