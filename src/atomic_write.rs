//! Writing output files so that an interrupted run never leaves a partial file: write a
//! uniquely named temporary file in the same folder (`.NAME.tmp-XXXXXX`), flush it to disk,
//! rename it over the target, then flush the folder so the rename itself survives a crash.
//! Threads (or processes) writing the same target each use their own temporary file; the
//! last rename wins, and every reader sees one complete version or none.

use std::io::Write;
use std::path::Path;

/// Write `bytes` to `path` atomically, creating parent folders.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("output");
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}.tmp-"))
        .tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    sync_dir(dir)
}

/// Flush a folder's entries to disk (a no-op where folders cannot be opened as files).
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    match std::fs::File::open(dir) {
        Ok(d) => d.sync_all().or(Ok(())),
        Err(_) => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/a.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(dir.path().join("sub")).unwrap().collect();
        assert_eq!(names.len(), 1);
    }

    #[test]
    fn threads_writing_one_target_never_expose_a_partial_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.bin");
        let versions: Vec<Vec<u8>> = (0..4u8).map(|k| vec![k; 1 << 20]).collect();
        let all = &versions;
        std::thread::scope(|s| {
            for v in all {
                let p = &p;
                s.spawn(move || {
                    for _ in 0..5 {
                        write_atomic(p, v).unwrap();
                        let seen = std::fs::read(p).unwrap();
                        assert!(all.contains(&seen), "a partial or mixed file");
                    }
                });
            }
        });
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "temporaries left behind");
    }
}
