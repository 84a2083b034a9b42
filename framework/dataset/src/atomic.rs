//! Write-to-temporary-then-rename, so readers and killed runs never see half a file, and the
//! clean-up of the temporaries that killed runs leave behind.
//!
//! Every file is written to `.NAME.tmp-PID` in its own folder (PID: the writing process), flushed
//! and renamed over `NAME`. A process killed mid-write leaves its temporary behind. Writers remove
//! the temporaries of processes that are no longer alive from a folder before they first write
//! into it ([`write_atomic`] does so itself, once per folder and process); a temporary whose
//! writer is alive is never touched, since that process may still be writing it. Readers never
//! open temporaries: they name the files they read, and code that lists a folder skips the
//! names [`is_temporary`] recognises.
//!
//! Liveness is the operating system's answer for that PID on this machine: a folder shared by
//! writers on several machines may lose a remote writer's temporary (its rename then fails).

use std::collections::HashSet;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

use super::DatasetError;

/// What follows the target's name in a temporary's name, before the writer's process id.
const TMP_MARKER: &str = ".tmp-";

/// The temporaries this process is writing now (in canonical folders: a folder may be spelled
/// several ways), so that a sweep never removes one of its own live temporaries.
static IN_FLIGHT: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
/// Folders this process has swept already (as spelled by the writer).
static SWEPT: Mutex<Option<HashSet<PathBuf>>> = Mutex::new(None);

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // The sets stay consistent even if a holder panicked: every update is a single push or remove.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The temporary [`write_atomic`] writes `path` through: `.NAME.tmp-PID` beside it.
pub fn temporary_path(path: &Path) -> Result<PathBuf, DatasetError> {
    let name = path
        .file_name()
        .ok_or_else(|| DatasetError::io(path, "not a file path"))?
        .to_string_lossy();
    Ok(folder_of(path).join(temporary_name(&name, std::process::id())))
}

fn temporary_name(name: &str, pid: u32) -> String {
    format!(".{name}{TMP_MARKER}{pid}")
}

fn folder_of(path: &Path) -> &Path {
    path.parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// The process id of the writer of `file_name` when it is a temporary (`.NAME.tmp-PID`), else
/// `None`.
pub fn temporary_owner(file_name: &str) -> Option<u32> {
    let rest = file_name.strip_prefix('.')?;
    let at = rest.rfind(TMP_MARKER)?;
    let (target, pid) = (&rest[..at], &rest[at + TMP_MARKER.len()..]);
    if target.is_empty() || pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok().filter(|&p| p > 0)
}

/// Whether `file_name` is a temporary of an atomic write (which no reader may open).
pub fn is_temporary(file_name: &str) -> bool {
    temporary_owner(file_name).is_some()
}

/// A process id that no process can hold: one past the kernel's `pid_max` (Linux). Tests plant a
/// dead writer's temporary under it; the id of an exited child would do only until the kernel
/// hands it out again (thread ids included), which on a busy machine happens within a test run.
pub fn unheld_pid() -> u32 {
    std::fs::read_to_string("/proc/sys/kernel/pid_max")
        .ok()
        .and_then(|s| s.trim().parse::<u32>().ok())
        .map_or(libc::pid_t::MAX as u32, |max| max + 1)
}

/// Whether process `pid` exists on this machine. Where that cannot be asked, every process
/// counts as alive (so nothing is removed).
fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false; // Above the largest process id: no such process.
        };
        // SAFETY: signal 0 only checks that `pid` (positive, so one process, never a group)
        // exists and may be signalled; nothing is sent.
        if unsafe { libc::kill(pid, 0) } == 0 {
            return true;
        }
        // EPERM: it exists but belongs to another user.
        std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// `path` with its folder made canonical (as given when that fails: the folder is missing).
fn canonical(path: &Path) -> PathBuf {
    match (std::fs::canonicalize(folder_of(path)), path.file_name()) {
        (Ok(dir), Some(name)) => dir.join(name),
        _ => path.to_path_buf(),
    }
}

/// Whether the temporary `file_name` in the canonical folder `dir` was left by a writer that is
/// gone: another process that no longer runs, or this one (a previous process with the same id)
/// when this process is not writing it now.
fn is_stale(dir: &Path, file_name: &str) -> bool {
    let Some(pid) = temporary_owner(file_name) else {
        return false;
    };
    if pid == std::process::id() {
        let path = dir.join(file_name);
        return !lock(&IN_FLIGHT).contains(&path);
    }
    !process_alive(pid)
}

/// Removes the temporaries (files or folders) in `dir` whose writer is no longer alive, and
/// returns their paths. A missing folder has none. Temporaries of live processes are kept.
pub fn remove_stale_temporaries(dir: &Path) -> Result<Vec<PathBuf>, DatasetError> {
    lock(&SWEPT)
        .get_or_insert_with(HashSet::new)
        .insert(dir.to_path_buf());
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(DatasetError::io(dir, e)),
    };
    let canonical_dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    let mut removed = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| DatasetError::io(dir, e))?;
        let name = entry.file_name();
        let Some(name) = name.to_str().filter(|n| is_temporary(n)) else {
            continue;
        };
        if !is_stale(&canonical_dir, name) {
            tracing::debug!(
                temporary = %entry.path().display(),
                "kept: its writer is alive"
            );
            continue;
        }
        let path = entry.path();
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        let result = if is_dir {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        match result {
            Ok(()) => {
                tracing::debug!(temporary = %path.display(), "removed: its writer is gone");
                removed.push(path);
            }
            // Another process swept it first.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(DatasetError::io(
                    &path,
                    format!("cannot remove this temporary of a writer that is gone: {e}"),
                ));
            }
        }
    }
    Ok(removed)
}

/// Sweeps `dir` unless this process did already; a failure only warns (the write itself may
/// still succeed, and the temporaries are never read).
fn sweep_once(dir: &Path) {
    if lock(&SWEPT).as_ref().is_some_and(|s| s.contains(dir)) {
        return;
    }
    if let Err(e) = remove_stale_temporaries(dir) {
        tracing::warn!(%e, "stale temporaries left in place");
    }
}

/// Marks a temporary as being written by this process until dropped.
#[derive(Debug)]
struct InFlight(PathBuf);

impl InFlight {
    /// Registers `tmp`, whose folder exists.
    fn register(tmp: &Path) -> Result<Self, DatasetError> {
        let path = canonical(tmp);
        let mut paths = lock(&IN_FLIGHT);
        if paths.contains(&path) {
            return Err(DatasetError::io(
                tmp,
                "another thread of this process is writing the same file",
            ));
        }
        paths.push(path.clone());
        Ok(Self(path))
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        let mut paths = lock(&IN_FLIGHT);
        if let Some(i) = paths.iter().position(|p| *p == self.0) {
            paths.swap_remove(i);
        }
    }
}

/// Writes `bytes` to `path` atomically: to a temporary file in the same folder (so the rename
/// stays on one file system), flushed to disk, then renamed over `path`. The first write of this
/// process into a folder removes the temporaries that dead writers left there.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
    let tmp = temporary_path(path)?;
    let _in_flight = InFlight::register(&tmp)?;
    sweep_once(folder_of(path));
    let result = (|| {
        let mut f = File::create(&tmp).map_err(|e| DatasetError::io(&tmp, e))?;
        f.write_all(bytes).map_err(|e| DatasetError::io(&tmp, e))?;
        f.sync_all().map_err(|e| DatasetError::io(&tmp, e))?;
        std::fs::rename(&tmp, path).map_err(|e| DatasetError::io(path, e))
    })();
    if result.is_err() {
        // Best effort: a failed write must not leave its temporary behind.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// A temporary folder `.NAME.tmp-PID` (for work files such as a download), removed when dropped;
/// a killed process's one is removed by the next sweep of its parent folder.
#[derive(Debug)]
pub struct TemporaryDir {
    path: PathBuf,
    _in_flight: InFlight,
}

impl TemporaryDir {
    /// Creates `parent/.NAME.tmp-PID` (and `parent`), first sweeping `parent` of dead writers'
    /// temporaries. A leftover folder of that name (a previous process with this id) is emptied.
    pub fn create(parent: &Path, name: &str) -> Result<Self, DatasetError> {
        std::fs::create_dir_all(parent).map_err(|e| DatasetError::io(parent, e))?;
        let path = parent.join(temporary_name(name, std::process::id()));
        let in_flight = InFlight::register(&path)?;
        sweep_once(parent);
        match std::fs::remove_dir_all(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(DatasetError::io(&path, e)),
        }
        std::fs::create_dir(&path).map_err(|e| DatasetError::io(&path, e))?;
        Ok(Self {
            path,
            _in_flight: in_flight,
        })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for TemporaryDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    /// The id of a process that has exited (and been reaped).
    fn dead_pid() -> u32 {
        unheld_pid()
    }

    #[test]
    fn temporary_names_are_recognised() {
        let p = temporary_path(Path::new("d/meta.json")).unwrap();
        let name = p.file_name().unwrap().to_str().unwrap();
        assert_eq!(name, format!(".meta.json.tmp-{}", std::process::id()));
        assert_eq!(temporary_owner(name), Some(std::process::id()));
        assert_eq!(temporary_owner(".best.safetensors.tmp-42"), Some(42));
        assert_eq!(temporary_owner(".a.tmp-1.tmp-7"), Some(7));
        for not_one in [
            "meta.json",
            "best.safetensors.tmp-42",
            ".tmp-42",
            ".x.tmp-",
            ".x.tmp-4a",
            ".x.tmp-0",
            ".x.tmp--3",
            ".x.tmp-99999999999999999999",
        ] {
            assert!(!is_temporary(not_one), "{not_one}");
        }
        assert_eq!(
            temporary_path(Path::new("x")).unwrap(),
            Path::new(".").join(format!(".x.tmp-{}", std::process::id()))
        );
    }

    #[test]
    fn only_the_temporaries_of_dead_writers_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let dead = dead_pid();
        // pid 1 always runs; this process's own id is alive too.
        let parent = std::os::unix::process::parent_id();
        let files = [
            (format!(".best.safetensors.tmp-{dead}"), false),
            (format!(".meta.json.tmp-{dead}"), false),
            (".last.safetensors.tmp-1".to_string(), true),
            (format!(".report.json.tmp-{parent}"), true),
            (format!("episode_00000.safetensors.tmp-{dead}"), true),
            ("meta.json".to_string(), true),
        ];
        for (f, _) in &files {
            std::fs::write(d.join(f), b"partial").unwrap();
        }
        let folder = d.join(format!(".fetch-dinov2-small.tmp-{dead}"));
        std::fs::create_dir(&folder).unwrap();
        std::fs::write(folder.join("wheel.whl"), b"partial").unwrap();
        // A temporary with this process's id that it is not writing: a previous process's.
        let mine = d.join(format!(
            ".episode_00003.safetensors.tmp-{}",
            std::process::id()
        ));
        std::fs::write(&mine, b"partial").unwrap();

        let mut removed = remove_stale_temporaries(d).unwrap();
        removed.sort();
        let mut expected: Vec<PathBuf> = files
            .iter()
            .filter(|(_, kept)| !kept)
            .map(|(f, _)| d.join(f))
            .chain([folder.clone(), mine.clone()])
            .collect();
        expected.sort();
        assert_eq!(removed, expected);
        for (f, kept) in &files {
            assert_eq!(d.join(f).exists(), *kept, "{f}");
        }
        assert!(!folder.exists() && !mine.exists());
        assert!(
            remove_stale_temporaries(&d.join("absent"))
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn a_write_sweeps_its_folder_once_and_keeps_its_own_temporary_while_writing() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("out");
        std::fs::create_dir(&d).unwrap();
        let stale = d.join(format!(".best.safetensors.tmp-{}", dead_pid()));
        std::fs::write(&stale, b"partial").unwrap();
        write_atomic(&d.join("last.safetensors"), b"complete").unwrap();
        assert!(!stale.exists());
        assert_eq!(
            std::fs::read(d.join("last.safetensors")).unwrap(),
            b"complete"
        );
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["last.safetensors"]);

        // While this process writes a temporary, a sweep leaves it alone.
        let tmp = temporary_path(&d.join("x.json")).unwrap();
        let guard = InFlight::register(&tmp).unwrap();
        std::fs::write(&tmp, b"being written").unwrap();
        assert!(remove_stale_temporaries(&d).unwrap().is_empty());
        assert!(tmp.exists());
        assert!(InFlight::register(&tmp).is_err(), "one writer per file");
        let alias = dir.path().join("out/../out").join(tmp.file_name().unwrap());
        assert!(InFlight::register(&alias).is_err(), "however it is spelled");
        let elsewhere = dir.path().join(tmp.file_name().unwrap());
        drop(InFlight::register(&elsewhere).expect("the same name in another folder"));
        drop(guard);
        assert_eq!(remove_stale_temporaries(&d).unwrap(), [tmp]);
    }

    #[test]
    fn a_temporary_folder_is_removed_when_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let t = TemporaryDir::create(&dir.path().join("home"), "fetch-x").unwrap();
        let name = t.path().file_name().unwrap().to_str().unwrap().to_owned();
        assert_eq!(temporary_owner(&name), Some(std::process::id()));
        std::fs::write(t.path().join("a"), b"1").unwrap();
        assert!(
            remove_stale_temporaries(&dir.path().join("home"))
                .unwrap()
                .is_empty()
        );
        let path = t.path().to_path_buf();
        drop(t);
        assert!(!path.exists());
    }
}
