//! The advisory lock over a whole cache folder, so that two runs cannot interleave their
//! writes, or one run's `gc` delete what the other is about to use.
//!
//! `std::fs::File::lock` (flock on Unix, LockFileEx on Windows) on `<cache>/lock`. The lock
//! belongs to the open file, so it is released when the [`Store`](super::Store) is dropped
//! and by the OS when a process dies, even by SIGKILL: no stale lock to clean up. Locks
//! conflict between open files even within one process, so two threads that each open the
//! store serialise too. Network file systems may not honour flock; keep caches local.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use super::CacheError;

/// Exclusive (a run, gc), shared (status, explain, report: reading only) or delegated (a
/// stage job of a cluster run, writing on behalf of its coordinator).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LockMode {
    /// One holder at a time; needed by everything that writes or removes.
    Exclusive,
    /// Any number of readers together, none while an exclusive holder runs.
    Shared,
    /// No lock taken: the process writes on behalf of one that holds the exclusive lock for
    /// it (the coordinator of a cluster run, whose stage jobs run on other nodes). Writes
    /// are atomic and content-addressed, so the jobs of one coordinator cannot corrupt each
    /// other; the coordinator's lock keeps `gc` and other runs out meanwhile.
    Delegated,
}

/// How to take the cache lock.
///
/// The default waits as long as needed and says so once through the caller's message
/// callback (like cargo's "Blocking waiting for file lock"); with a `timeout` the open
/// fails with [`CacheError::Busy`] once it has waited that long (`Duration::ZERO`: fail at
/// once, for a `--no-wait` flag or CI).
#[derive(Clone, Debug)]
pub struct LockOptions {
    pub mode: LockMode,
    /// `None`: wait indefinitely.
    pub timeout: Option<Duration>,
    /// Retry interval while waiting with a timeout.
    pub poll: Duration,
}

impl LockOptions {
    /// Exclusive, waiting indefinitely.
    pub fn exclusive() -> Self {
        LockOptions {
            mode: LockMode::Exclusive,
            timeout: None,
            poll: Duration::from_millis(100),
        }
    }

    /// Shared (read-only), waiting indefinitely.
    pub fn shared() -> Self {
        LockOptions {
            mode: LockMode::Shared,
            ..Self::exclusive()
        }
    }

    /// Give up with [`CacheError::Busy`] after waiting `timeout`.
    pub fn with_timeout(mut self, timeout: Duration) -> Self {
        self.timeout = Some(timeout);
        self
    }
}

impl Default for LockOptions {
    fn default() -> Self {
        Self::exclusive()
    }
}

/// A held cache lock; released on drop.
#[derive(Debug)]
pub(crate) struct CacheLock {
    file: File,
    mode: LockMode,
}

impl CacheLock {
    /// Take the lock on `path` (created if absent). If another holder has it, `on_wait` is
    /// called once with a message naming the holder, then this waits per `opts`.
    pub(crate) fn acquire(
        path: &Path,
        opts: &LockOptions,
        on_wait: &mut dyn FnMut(&str),
    ) -> Result<Self, CacheError> {
        let lock_err = |source| CacheError::Lock {
            path: path.to_owned(),
            source,
        };
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(lock_err)?;
        if opts.mode == LockMode::Delegated {
            return Ok(CacheLock {
                file,
                mode: opts.mode,
            });
        }
        let try_take = || match opts.mode {
            LockMode::Exclusive | LockMode::Delegated => file.try_lock(),
            LockMode::Shared => file.try_lock_shared(),
        };
        let start = Instant::now();
        let mut told = false;
        loop {
            match try_take() {
                Ok(()) => break,
                Err(TryLockError::WouldBlock) => {}
                Err(TryLockError::Error(e)) => return Err(lock_err(e)),
            }
            let holder = read_holder(path);
            if let Some(timeout) = opts.timeout
                && start.elapsed() >= timeout
            {
                return Err(CacheError::Busy {
                    path: path.to_owned(),
                    waited_s: start.elapsed().as_secs_f64(),
                    holder,
                });
            }
            if !told {
                told = true;
                on_wait(&format!(
                    "waiting for the cache lock `{}`, held by another driftlab run{}",
                    path.display(),
                    holder.map(|h| format!(" ({h})")).unwrap_or_default()
                ));
            }
            match opts.timeout {
                None => {
                    match opts.mode {
                        LockMode::Exclusive | LockMode::Delegated => file.lock(),
                        LockMode::Shared => file.lock_shared(),
                    }
                    .map_err(lock_err)?;
                    break;
                }
                Some(timeout) => std::thread::sleep(
                    opts.poll
                        .min(timeout.saturating_sub(start.elapsed()))
                        .max(Duration::from_millis(1)),
                ),
            }
        }
        let mut lock = CacheLock {
            file,
            mode: opts.mode,
        };
        if lock.mode == LockMode::Exclusive {
            // Informational only: who holds it, for the next run's message.
            let _ = lock.write_holder(&format!(
                "pid {} since {}",
                std::process::id(),
                super::timestamp::now_utc()
            ));
        }
        Ok(lock)
    }

    pub(crate) fn mode(&self) -> LockMode {
        self.mode
    }

    fn write_holder(&mut self, text: &str) -> std::io::Result<()> {
        self.file.set_len(0)?;
        self.file.rewind()?;
        self.file.write_all(text.as_bytes())?;
        self.file.flush()
    }
}

impl Drop for CacheLock {
    fn drop(&mut self) {
        if self.mode == LockMode::Exclusive {
            let _ = self.file.set_len(0);
        }
        let _ = self.file.unlock();
    }
}

/// What the exclusive holder wrote into the lock file, if anything.
fn read_holder(path: &Path) -> Option<String> {
    let mut s = String::new();
    File::open(path).ok()?.read_to_string(&mut s).ok()?;
    let s = s.trim();
    (!s.is_empty()).then(|| s.to_owned())
}
