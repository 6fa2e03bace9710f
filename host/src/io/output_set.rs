//! Output sets: the files of one run written as one, so that a failed run adds no file and
//! replaces none, and no output replaces one of the command's inputs or a secret key.
//!
//! A set is staged in a hidden folder beside its target, `.hwirl-out-PID-*` (`PID` the
//! process's id), which a run that ends normally or fails removes. For a run that is
//! interrupted, the binary's signal handler calls [`remove_unfinished`] before the process
//! dies of the signal, and a run killed outright (SIGKILL, a crash) leaves folders whose
//! process is gone: the next [`OutputSet::begin`] beside them removes those of its own user
//! ([`remove_stale`]).

use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

use crate::io::files::refuse_secret_key;

/// Whether `a` and `b` are the same existing file (or directory).
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// An output that cannot be written: which file, and why.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {error}", path.display())]
pub struct WriteError {
    /// The file (its final place, not a temporary one).
    pub path: PathBuf,
    /// What went wrong.
    pub error: io::Error,
}

impl WriteError {
    fn new(path: &Path, error: io::Error) -> WriteError {
        WriteError {
            path: path.to_path_buf(),
            error,
        }
    }
}

/// Refuse `out` as an output when it is one of the command's `inputs` (or a secret key):
/// writing it would destroy what the command read.
pub fn refuse_input(out: &Path, inputs: &[&Path]) -> Result<(), WriteError> {
    if let Some(input) = inputs.iter().find(|i| same_file(out, i)) {
        return Err(WriteError::new(
            out,
            io::Error::new(
                io::ErrorKind::AlreadyExists,
                format!(
                    "it is an input of this command ({}); refusing to overwrite it",
                    input.display()
                ),
            ),
        ));
    }
    refuse_secret_key(out).map_err(|e| WriteError::new(out, e))
}

/// The staging folders of this process's output sets that are not finished: what
/// [`remove_unfinished`] removes.
static UNFINISHED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// The list of unfinished staging folders (a panic elsewhere does not make it unusable).
fn unfinished() -> MutexGuard<'static, Vec<PathBuf>> {
    UNFINISHED.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The prefix of this process's staging folders (`.hwirl-out-PID-`) or backup folders
/// (`.hwirl-old-PID-`).
fn prefix(kind: &str) -> String {
    format!(".hwirl-{kind}-{}-", std::process::id())
}

/// Remove the staging folder of every unfinished output set of this process (for a signal
/// handler: the process is about to end, and a later commit would find nothing to move).
/// A commit that is moving files in finishes first, so that its target is left whole.
/// (Only the binary handles signals: `cli::signals`.)
#[cfg(feature = "cli")]
pub fn remove_unfinished() {
    let mut folders = unfinished();
    for folder in folders.drain(..) {
        let _ = std::fs::remove_dir_all(folder);
    }
}

/// Remove the staging and backup folders in `dir` of runs of this user whose process is
/// gone (`.hwirl-out-PID-*`, `.hwirl-old-PID-*` with no process `PID`): a run killed
/// where no handler could clean up. Folders of live processes, of other users and of
/// other names stay. Best effort: a folder that cannot be read or removed is left.
/// Returns how many were removed.
pub fn remove_stale(dir: &Path) -> usize {
    use std::os::unix::fs::MetadataExt as _;
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let uid = rustix::process::geteuid().as_raw();
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(stale_pid) else {
            continue;
        };
        let mine = entry.metadata().is_ok_and(|m| m.is_dir() && m.uid() == uid);
        let gone = rustix::process::Pid::from_raw(pid).is_some_and(|pid| {
            rustix::process::test_kill_process(pid) == Err(rustix::io::Errno::SRCH)
        });
        if mine && gone && std::fs::remove_dir_all(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// The process id in a staging or backup folder's name (`.hwirl-out-PID-*`), unless it is
/// this process's own.
fn stale_pid(name: &str) -> Option<i32> {
    let rest = name
        .strip_prefix(".hwirl-out-")
        .or_else(|| name.strip_prefix(".hwirl-old-"))?;
    let (pid, _) = rest.split_once('-')?;
    let pid: i32 = pid.parse().ok()?;
    (pid.unsigned_abs() != std::process::id()).then_some(pid)
}

/// A set of output files written as one: into a temporary folder beside the target
/// folder, then moved in, with the report last, so that a failed run adds no file and
/// replaces none.
#[derive(Debug)]
pub struct OutputSet {
    target: PathBuf,
    stage: tempfile::TempDir,
    inputs: Vec<PathBuf>,
}

impl OutputSet {
    /// Begin a set of outputs for the folder `target`, refusing at commit any file that is
    /// one of `inputs` (or a secret key).
    ///
    /// # Errors
    /// The temporary folder cannot be made beside `target`.
    pub fn begin(target: &Path, inputs: &[&Path]) -> Result<OutputSet, WriteError> {
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if target.exists() && !target.is_dir() {
            return Err(WriteError::new(
                target,
                io::Error::new(io::ErrorKind::AlreadyExists, "not a folder"),
            ));
        }
        std::fs::create_dir_all(&parent).map_err(|e| WriteError::new(&parent, e))?;
        remove_stale(&parent);
        let mut folders = unfinished();
        let stage = tempfile::Builder::new()
            .prefix(&prefix("out"))
            .tempdir_in(&parent)
            .map_err(|e| WriteError::new(target, e))?;
        folders.push(stage.path().to_path_buf());
        Ok(OutputSet {
            target: target.to_path_buf(),
            stage,
            inputs: inputs.iter().map(|p| p.to_path_buf()).collect(),
        })
    }

    /// The temporary folder to write the outputs into (with sub-folders if need be).
    pub fn dir(&self) -> &Path {
        self.stage.path()
    }

    /// Move every file written into [`OutputSet::dir`] to the same place under the
    /// target, the files named in `last` (relative paths, e.g. `report.json`) after all
    /// others. All or nothing: every destination is checked first (not an input, not a
    /// secret key, not a folder), and if a move still fails the files moved so far are
    /// put back as they were.
    ///
    /// # Errors
    /// The first file that cannot be written, named by its final path.
    pub fn commit(self, last: &[&str]) -> Result<(), WriteError> {
        // A signal's clean-up waits until the files are moved in or put back (the lock is
        // released before `self` is dropped, which takes it again).
        let _moving = unfinished();
        let mut files = Vec::new();
        collect_files(self.stage.path(), Path::new(""), &mut files)
            .map_err(|e| WriteError::new(&self.target, e))?;
        files.sort_by_key(|rel| last.iter().position(|l| rel == Path::new(l)));
        let inputs: Vec<&Path> = self.inputs.iter().map(PathBuf::as_path).collect();
        for rel in &files {
            let dest = self.target.join(rel);
            refuse_input(&dest, &inputs)?;
            if dest.is_dir() {
                return Err(WriteError::new(
                    &dest,
                    io::Error::new(io::ErrorKind::IsADirectory, "a folder is in the way"),
                ));
            }
        }
        let backup = tempfile::Builder::new()
            .prefix(&prefix("old"))
            .tempdir_in(self.stage.path().parent().unwrap_or(Path::new(".")))
            .map_err(|e| WriteError::new(&self.target, e))?;
        let created_target = !self.target.exists();
        let mut done: Vec<(PathBuf, Option<PathBuf>)> = Vec::new();
        let mut made_dirs: Vec<PathBuf> = Vec::new();
        let result = (|| {
            for (i, rel) in files.iter().enumerate() {
                let dest = self.target.join(rel);
                if let Some(dir) = dest.parent() {
                    make_dirs(dir, &mut made_dirs).map_err(|e| WriteError::new(&dest, e))?;
                }
                let old = if dest.exists() {
                    let keep = backup.path().join(i.to_string());
                    std::fs::rename(&dest, &keep).map_err(|e| WriteError::new(&dest, e))?;
                    Some(keep)
                } else {
                    None
                };
                done.push((dest.clone(), old));
                std::fs::rename(self.stage.path().join(rel), &dest)
                    .map_err(|e| WriteError::new(&dest, e))?;
            }
            Ok(())
        })();
        if result.is_err() {
            // Put back what was there, newest first; best effort, the error is the first one.
            for (dest, old) in done.iter().rev() {
                let _ = std::fs::remove_file(dest);
                if let Some(old) = old {
                    let _ = std::fs::rename(old, dest);
                }
            }
            for dir in made_dirs.iter().rev() {
                let _ = std::fs::remove_dir(dir);
            }
            if created_target {
                let _ = std::fs::remove_dir(&self.target);
            }
        }
        result
    }
}

impl Drop for OutputSet {
    /// The staging folder is no longer unfinished (its `TempDir` removes it next).
    fn drop(&mut self) {
        let stage = self.stage.path();
        unfinished().retain(|folder| folder != stage);
    }
}

/// Every file under `dir` (relative to the stage root, as `rel`), depth first.
fn collect_files(dir: &Path, rel: &Path, out: &mut Vec<PathBuf>) -> io::Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir.join(rel))?.collect::<Result<_, _>>()?;
    entries.sort_by_key(std::fs::DirEntry::file_name);
    for entry in entries {
        let path = rel.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            collect_files(dir, &path, out)?;
        } else {
            out.push(path);
        }
    }
    Ok(())
}

/// Create `dir` and its missing parents, recording each one made (outermost first).
fn make_dirs(dir: &Path, made: &mut Vec<PathBuf>) -> io::Result<()> {
    if dir.as_os_str().is_empty() || dir.is_dir() {
        return Ok(());
    }
    if let Some(parent) = dir.parent() {
        make_dirs(parent, made)?;
    }
    std::fs::create_dir(dir)?;
    made.push(dir.to_path_buf());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_moves_in_whole_with_the_report() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let set = OutputSet::begin(&out, &[]).unwrap();
        std::fs::write(set.dir().join("policy.csv"), "state,action\n").unwrap();
        std::fs::write(set.dir().join("report.json"), "{}").unwrap();
        set.commit(&["report.json"]).unwrap();
        assert!(out.join("policy.csv").exists() && out.join("report.json").exists());
    }
    use crate::io::files::{is_secret_key, write_bytes_atomically};

    #[test]
    fn an_output_set_moves_in_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("a.csv"), "old a").unwrap();
        // b.csv is blocked by a folder: a.csv keeps its old text, c.csv never appears.
        std::fs::create_dir(out.join("b.csv")).unwrap();
        let set = OutputSet::begin(&out, &[]).unwrap();
        for name in ["a.csv", "b.csv", "c.csv"] {
            std::fs::write(set.dir().join(name), "new").unwrap();
        }
        let e = set.commit(&["c.csv"]).unwrap_err();
        assert_eq!(e.path, out.join("b.csv"));
        assert_eq!(std::fs::read_to_string(out.join("a.csv")).unwrap(), "old a");
        assert!(!out.join("c.csv").exists());
        // Nothing is left beside the target.
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1, "{names:?}");
        // A target that did not exist and a sub-folder: all moved in, the report last.
        let fresh = dir.path().join("fresh");
        let set = OutputSet::begin(&fresh, &[]).unwrap();
        std::fs::create_dir(set.dir().join("policies")).unwrap();
        std::fs::write(set.dir().join("policies/x.csv"), "x").unwrap();
        std::fs::write(set.dir().join("report.json"), "{}").unwrap();
        set.commit(&["report.json"]).unwrap();
        assert_eq!(
            std::fs::read_to_string(fresh.join("policies/x.csv")).unwrap(),
            "x"
        );
        assert!(fresh.join("report.json").exists());
        // A set dropped without a commit (a failed run) adds nothing.
        let never = dir.path().join("never");
        let set = OutputSet::begin(&never, &[]).unwrap();
        std::fs::write(set.dir().join("k.key"), "new").unwrap();
        drop(set);
        assert!(!never.exists());
    }

    #[test]
    fn no_output_replaces_a_secret_key_or_an_input() {
        let dir = tempfile::tempdir().unwrap();
        let key = dir.path().join("hwirl.key");
        std::fs::write(&key, format!("ed25519-secret-key {}\n", "0".repeat(64))).unwrap();
        let pem = dir.path().join("k.pem");
        std::fs::write(&pem, "-----BEGIN PRIVATE KEY-----\nMC4CAQ==\n").unwrap();
        for path in [&key, &pem] {
            assert!(is_secret_key(path));
            let e = write_bytes_atomically(path, b"image").unwrap_err();
            assert!(e.to_string().contains("secret key"), "{e}");
        }
        let input = dir.path().join("p.csv");
        std::fs::write(&input, "state,action\n").unwrap();
        let e = refuse_input(&dir.path().join("./p.csv"), &[&input]).unwrap_err();
        assert!(e.to_string().contains("input of this command"), "{e}");
        assert!(refuse_input(&dir.path().join("q.csv"), &[&input]).is_ok());
    }
}
