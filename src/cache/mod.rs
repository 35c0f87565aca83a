//! The content-addressed cache: stage keys, the object store with its run records, the
//! lock file next to the pipeline, and input file hashing.
//!
//! Pure infrastructure: nothing here knows a particular stage. A stage instance is cached
//! under a [`StageKey`] (blake3 of the canonical JSON of its kind, `VERSION`, resolved
//! parameters and input hashes — never mtimes, never map iteration order). A run:
//!
//! 1. opens the [`Store`] (this takes the advisory lock over the whole cache; a second run
//!    waits, or fails after a timeout if one is set: see [`LockOptions`]);
//! 2. hashes input files with the [`FileHasher`] (a size+mtime+inode memo skips unchanged
//!    logs);
//! 3. per stage, builds the key and asks [`Store::get`]; on a miss runs the stage and
//!    [`Store::put`]s its outputs (failed stages are never put);
//! 4. writes the [`PipelineLock`] (`<pipeline stem>.lock`) from the run records, and saves
//!    the file-hash memo.
//!
//! Layout of the cache folder (default [`Store::default_dir`]: `.driftlab-cache/` next to
//! the pipeline):
//!
//! ```text
//! .driftlab-cache/
//!   lock                 advisory lock (File::lock); the exclusive holder writes its pid
//!   objects/ab/cdef…     artefact bytes, named by their blake3 (2 hex digits fan-out)
//!   runs/<key>.json      run record of one successful stage execution (RunRecord)
//!   hashes.json          input file hash memo (FileHasher), an optimisation only
//!   tmp/                 scratch space for stages; emptied by gc
//! ```
//!
//! Every file is written with [`crate::atomic_write::write_atomic`] (temporary file beside
//! the target, fsync, rename), so an object or record is either complete or absent; a run
//! killed mid-write leaves only a `.NAME.tmp-XXXXXX` file, which nothing reads and
//! [`Store::gc`] removes.

mod cache_lock;
mod canonical;
mod error;
pub mod file_hash;
pub mod key;
pub mod lock_file;
pub mod store;
pub(crate) mod timestamp;

pub use cache_lock::{LockMode, LockOptions};
pub use error::CacheError;
pub use file_hash::{FileHasher, HashStats};
pub use key::{KeyChange, KeyDoc, StageKey};
pub use lock_file::{LockEntry, PipelineLock};
pub use store::{GcReport, OutputRef, RunRecord, Store};

/// The tool version recorded in run records and the lock file (not part of any key).
pub const TOOL_VERSION: &str = env!("CARGO_PKG_VERSION");

/// blake3 of `bytes`, as 64 lower-case hex digits (object names, input hashes).
pub fn hash_bytes(bytes: &[u8]) -> String {
    blake3::hash(bytes).to_hex().to_string()
}

/// Whether `s` is a blake3 hex hash as this cache writes them (64 lower-case hex digits).
/// Hashes read from files are checked before they become paths.
pub fn is_hash(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

fn check_hash(s: &str) -> Result<(), CacheError> {
    if is_hash(s) {
        Ok(())
    } else {
        Err(CacheError::BadHash { hash: s.to_owned() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashes_are_blake3_hex() {
        // blake3("") from the reference test vectors.
        assert_eq!(
            hash_bytes(b""),
            "af1349b9f5f9a1a6a0404dea36dcc9499bcb25c9adc112b7cc9a93cae41f3262"
        );
        assert!(is_hash(&hash_bytes(b"x")));
        assert!(!is_hash(
            "AF1349B9F5F9A1A6A0404DEA36DCC9499BCB25C9ADC112B7CC9A93CAE41F3262"
        ));
        assert!(!is_hash("../../etc/passwd"));
        assert!(!is_hash(""));
    }
}
