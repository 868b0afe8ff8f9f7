//! File output at the edge of the library: every write is atomic.
//!
//! Files are written to a temporary sibling (`.NAME.tmp-PID`) and renamed into place, so
//! a failed or interrupted run never leaves a half-written output (the project's
//! standard). Every temporary file is registered while it exists, so that a signal
//! handler ([`abandon_and_exit`]) can remove them all before the process ends, and the
//! renames of one [`write_all_atomic`] happen under the same lock, so that an interrupted
//! run leaves either every output or none. Temporary files of processes that were killed
//! outright (`kill -9`, a power cut) are swept away the next time a folder is written
//! ([`sweep_stale_temps`]).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use rayon::prelude::*;

use crate::error::{Error, Result};

/// What exists on disk only while this process is writing: temporary files and scratch
/// folders, removed by [`abandon_and_exit`] when the process is told to stop.
#[derive(Default)]
struct Scratch {
    files: Vec<PathBuf>,
    dirs: Vec<PathBuf>,
    /// Folders already swept of stale temporary files by this process.
    swept: Vec<PathBuf>,
}

static SCRATCH: Mutex<Scratch> = Mutex::new(Scratch {
    files: Vec::new(),
    dirs: Vec::new(),
    swept: Vec::new(),
});

/// The registry, even after a panic elsewhere poisoned it: its lists stay meaningful.
fn scratch() -> MutexGuard<'static, Scratch> {
    SCRATCH
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Registers a scratch folder (for example the bench's work folder) so that a signal
/// removes it; [`forget_scratch_dir`] when it has been removed normally.
pub fn register_scratch_dir(dir: &Path) {
    scratch().dirs.push(dir.to_path_buf());
}

/// Forgets a scratch folder registered with [`register_scratch_dir`].
pub fn forget_scratch_dir(dir: &Path) {
    scratch().dirs.retain(|d| d != dir);
}

/// Removes every registered temporary file and scratch folder and ends the process with
/// `code`. Called from the signal thread: it keeps the registry locked until the process
/// is gone, so no writer can create a new temporary file or rename a staged one after the
/// cleanup (a writer that holds the lock finishes its renames first).
pub fn abandon_and_exit(code: i32) -> ! {
    let guard = scratch();
    for file in &guard.files {
        let _ = std::fs::remove_file(file);
    }
    for dir in &guard.dirs {
        let _ = std::fs::remove_dir_all(dir);
    }
    // The guard is deliberately held: other threads block on the lock until exit.
    std::mem::forget(guard);
    std::process::exit(code)
}

/// The temporary sibling of `path` for this process.
fn temp_path(path: &Path) -> Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| {
        Error::invalid(
            path.display().to_string(),
            "an output path needs a file name",
        )
    })?;
    Ok(path.with_file_name(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    )))
}

/// The process id in a temporary file's name (`.NAME.tmp-PID`), if it is one.
fn temp_owner(name: &str) -> Option<u32> {
    if !name.starts_with('.') {
        return None;
    }
    let (_, pid) = name.rsplit_once(".tmp-")?;
    pid.parse().ok()
}

/// Whether process `pid` still runs (Linux: its /proc entry exists).
fn process_alive(pid: u32) -> bool {
    Path::new("/proc").join(pid.to_string()).exists()
}

/// Removes from `dir` the temporary files (`.NAME.tmp-PID`) of processes that no longer
/// run: what a killed run left behind. Each folder is swept once per process. Returns the
/// files removed.
pub fn sweep_stale_temps(dir: &Path) -> Vec<PathBuf> {
    let key = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
    {
        let mut guard = scratch();
        if guard.swept.contains(&key) {
            return Vec::new();
        }
        guard.swept.push(key);
    }
    let own = std::process::id();
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return removed;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = temp_owner(&name.to_string_lossy()) else {
            continue;
        };
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if pid != own
            && is_file
            && !process_alive(pid)
            && std::fs::remove_file(entry.path()).is_ok()
        {
            removed.push(entry.path());
        }
    }
    removed
}

/// The folder a file is written into ("." for a bare name).
fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Creates `temp` and writes `bytes` into it, registered while it exists. On failure the
/// temporary file is removed again (a full disk leaves nothing behind).
fn stage(temp: &Path, bytes: &[u8], sync: bool) -> std::io::Result<()> {
    let mut file = {
        // Registered and created under the lock, so that a signal never misses a file.
        let mut guard = scratch();
        guard.files.push(temp.to_path_buf());
        std::fs::File::create(temp)
    }
    .inspect_err(|_| unregister(temp))?;
    let written = file
        .write_all(bytes)
        .and_then(|()| if sync { file.sync_all() } else { Ok(()) });
    if let Err(e) = written {
        drop(file);
        let _ = std::fs::remove_file(temp);
        unregister(temp);
        return Err(e);
    }
    Ok(())
}

fn unregister(temp: &Path) {
    scratch().files.retain(|f| f != temp);
}

/// Refuses an output path that names a folder (or anything but a regular file or
/// nothing), before anything is written.
pub fn check_writable_path(path: &Path) -> Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(meta) if meta.is_dir() => Err(Error::invalid(
            path.display().to_string(),
            "this output is a folder; give a file name",
        )),
        Ok(meta) if meta.file_type().is_symlink() => match std::fs::metadata(path) {
            Ok(target) if target.is_dir() => Err(Error::invalid(
                path.display().to_string(),
                "this output is a link to a folder; give a file name",
            )),
            _ => Ok(()),
        },
        Ok(meta) if !meta.is_file() => Err(Error::invalid(
            path.display().to_string(),
            "this output is not a regular file (a pipe, socket or device); give a file name",
        )),
        _ => Ok(()),
    }
}

/// Writes `bytes` to `path` atomically, creating the parent folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    check_writable_path(path)?;
    let parent = parent_of(path);
    std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
    sweep_stale_temps(&parent);
    let temp = temp_path(path)?;
    stage(&temp, bytes, true).map_err(|e| Error::io(path, e))?;
    let guard = scratch();
    let renamed = std::fs::rename(&temp, path);
    drop(guard);
    unregister(&temp);
    renamed.map_err(|e| {
        let _ = std::fs::remove_file(&temp);
        Error::io(path, e)
    })
}

/// Writes several files so that either all of them appear or none: everything is first
/// written to temporary files, and only then renamed into place. Any failure removes
/// every temporary file; a failure while renaming also removes the files already renamed
/// by this call that did not exist before it.
pub fn write_all_atomic(files: &[(PathBuf, Vec<u8>)]) -> Result<()> {
    for (path, _) in files {
        check_writable_path(path)?;
    }
    let discard = |staged: &[(PathBuf, PathBuf)]| {
        for (temp, _) in staged {
            let _ = std::fs::remove_file(temp);
            unregister(temp);
        }
    };
    let mut targets: Vec<(PathBuf, &PathBuf, &[u8])> = Vec::with_capacity(files.len());
    let mut seen = std::collections::HashSet::new();
    for (path, bytes) in files {
        if !seen.insert(path) {
            return Err(Error::invalid(
                path.display().to_string(),
                "this output is written twice by one command",
            ));
        }
        let parent = parent_of(path);
        std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        sweep_stale_temps(&parent);
        targets.push((temp_path(path)?, path, bytes));
    }
    // Staged in parallel: copying the bytes into the page cache was one core's work at
    // the end of `paintbake demo` (a quarter of a second for its 100 MB).
    let results: Vec<Result<(PathBuf, PathBuf)>> = targets
        .into_par_iter()
        .with_max_len(1)
        .map(|(temp, path, bytes)| {
            stage(&temp, bytes, false)
                .map(|()| (temp, path.clone()))
                .map_err(|e| Error::io(path, e))
        })
        .collect();
    let mut staged: Vec<(PathBuf, PathBuf)> = Vec::with_capacity(results.len());
    let mut failure = None;
    for result in results {
        match result {
            Ok(pair) => staged.push(pair),
            Err(e) => {
                failure.get_or_insert(e);
            }
        }
    }
    if let Some(e) = failure {
        discard(&staged);
        return Err(e);
    }
    // Renames under the lock: a signal arriving now waits until every file is in place.
    let guard = scratch();
    let mut renamed: Vec<&Path> = Vec::new();
    let mut failure = None;
    for (temp, path) in &staged {
        let existed = path.exists();
        match std::fs::rename(temp, path) {
            Ok(()) if !existed => renamed.push(path),
            Ok(()) => {}
            Err(e) => {
                failure = Some(Error::io(path, e));
                break;
            }
        }
    }
    if failure.is_some() {
        for path in &renamed {
            let _ = std::fs::remove_file(path);
        }
    }
    drop(guard);
    discard(&staged);
    failure.map_or(Ok(()), Err)
}

/// The manifest of a folder paintbake writes as a whole (`demo DIR`, `--exr DIR`,
/// `--ktx2 DIR`): what it wrote there last, so that it only ever writes into a new folder
/// or its own, and never over a file someone changed since (like the templates'
/// manifest, [`crate::workflow::manifest`]).
pub const OUTPUT_MANIFEST: &str = ".paintbake-output.json";

/// A folder paintbake may write into, with what it wrote there before.
#[derive(Clone, Debug)]
pub struct OwnedFolder {
    pub dir: PathBuf,
    /// The option or command that writes it, for messages (`--exr`, `demo`).
    what: String,
    /// File name (relative, `/` separators) to the hash of the bytes last written.
    written: std::collections::BTreeMap<String, String>,
    force: bool,
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct OutputManifest {
    version: u32,
    writer: String,
    files: std::collections::BTreeMap<String, String>,
}

impl OwnedFolder {
    /// Opens `dir` for writing by `what`: a folder that does not exist or is empty, or
    /// one with paintbake's output manifest. Any other folder, or a file of that name, is
    /// refused unless `force`.
    pub fn open(dir: &Path, what: &str, force: bool) -> Result<Self> {
        let refuse =
            |message: String| Err(Error::invalid(format!("{what} {}", dir.display()), message));
        let mut folder = OwnedFolder {
            dir: dir.to_path_buf(),
            what: what.to_string(),
            written: Default::default(),
            force,
        };
        match std::fs::metadata(dir) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(folder),
            Err(e) => return Err(Error::io(dir, e)),
            Ok(meta) if !meta.is_dir() => return refuse("is not a folder".into()),
            Ok(_) => {}
        }
        let manifest = dir.join(OUTPUT_MANIFEST);
        match std::fs::read(&manifest) {
            Ok(bytes) => {
                let parsed: OutputManifest = serde_json::from_slice(&bytes).map_err(|e| {
                    Error::invalid(
                        manifest.display().to_string(),
                        format!(
                            "not a paintbake output manifest ({e}); remove it, or pass --force"
                        ),
                    )
                })?;
                folder.written = parsed.files;
                Ok(folder)
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let empty = std::fs::read_dir(dir)
                    .map_err(|e| Error::io(dir, e))?
                    .next()
                    .is_none();
                if empty || force {
                    Ok(folder)
                } else {
                    refuse(format!(
                        "the folder exists and paintbake did not write it (it has no {OUTPUT_MANIFEST}); choose a new folder, or pass --force to write into it anyway"
                    ))
                }
            }
            Err(e) => Err(Error::io(&manifest, e)),
        }
    }

    fn key(&self, path: &Path) -> Option<String> {
        let relative = path.strip_prefix(&self.dir).ok()?;
        Some(relative.to_string_lossy().replace('\\', "/"))
    }

    /// Refuses to replace a file in the folder that paintbake did not write there, or
    /// that changed since it did, unless forced.
    pub fn check(&self, paths: &[&Path]) -> Result<()> {
        if self.force {
            return Ok(());
        }
        for path in paths {
            let Some(key) = self.key(path) else { continue };
            let Ok(current) = std::fs::read(path) else {
                continue;
            };
            let state = match self.written.get(&key) {
                None => "was not written by paintbake",
                Some(hash) if !crate::workflow::manifest::same_content(hash, &current) => {
                    "was changed since paintbake wrote it"
                }
                Some(_) => continue,
            };
            return Err(Error::invalid(
                path.display().to_string(),
                format!(
                    "{} would replace this file, which {state}; move it away, or pass --force",
                    self.what
                ),
            ));
        }
        Ok(())
    }

    /// The manifest file recording `files` (those inside the folder) on top of what was
    /// written before, to be written with them.
    pub fn manifest(&self, files: &[(PathBuf, Vec<u8>)]) -> (PathBuf, Vec<u8>) {
        self.manifest_of(&self.hashed(files))
    }

    /// The manifest keys and content hashes of `files` inside the folder (the manifest
    /// itself left out), hashed once and in parallel: the demo's folders hold 100 MB, and
    /// hashing it twice on one core was 3% of `paintbake demo`.
    fn hashed(&self, files: &[(PathBuf, Vec<u8>)]) -> Vec<(String, String)> {
        files
            .par_iter()
            .filter_map(|(path, bytes)| {
                let key = self.key(path).filter(|k| k != OUTPUT_MANIFEST)?;
                Some((key, crate::workflow::manifest::content_hash(bytes)))
            })
            .collect()
    }

    /// The manifest file with `hashed` recorded on top of what was written before.
    fn manifest_of(&self, hashed: &[(String, String)]) -> (PathBuf, Vec<u8>) {
        let mut written = self.written.clone();
        written.extend(hashed.iter().cloned());
        let manifest = OutputManifest {
            version: 1,
            writer: self.what.clone(),
            files: written,
        };
        let mut bytes = serde_json::to_vec_pretty(&manifest).expect("manifests serialise");
        bytes.push(b'\n');
        (self.dir.join(OUTPUT_MANIFEST), bytes)
    }

    /// Checks `files` against the folder ([`OwnedFolder::check`]) and writes them with
    /// the updated manifest, all or none.
    pub fn write(&mut self, files: Vec<(PathBuf, Vec<u8>)>) -> Result<()> {
        self.check(&files.iter().map(|(p, _)| p.as_path()).collect::<Vec<_>>())?;
        let hashed = self.hashed(&files);
        let mut all = files;
        all.push(self.manifest_of(&hashed));
        write_all_atomic(&all)?;
        self.written.extend(hashed);
        Ok(())
    }

    /// Records files already written into the folder (read back from disk) in its
    /// manifest, and writes the manifest.
    pub fn record_written(&mut self, paths: &[&Path]) -> Result<()> {
        let mut files = Vec::new();
        for path in paths {
            let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            files.push((path.to_path_buf(), bytes));
        }
        let hashed = self.hashed(&files);
        let (path, bytes) = self.manifest_of(&hashed);
        write_atomic(&path, &bytes)?;
        self.written.extend(hashed);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("paintbake-io-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn temps_in(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp-"))
            .collect()
    }

    #[test]
    fn atomic_write_leaves_no_temporary_files() {
        let dir = scratch_dir("atomic");
        let file = dir.join("sub/out.bin");
        write_atomic(&file, b"hello").unwrap();
        assert_eq!(std::fs::read(&file).unwrap(), b"hello");
        let entries: Vec<_> = std::fs::read_dir(file.parent().unwrap()).unwrap().collect();
        assert_eq!(entries.len(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_folder_as_output_is_refused_before_anything_is_written() {
        let dir = scratch_dir("folder");
        std::fs::create_dir(dir.join("out.glb")).unwrap();
        let files = vec![
            (dir.join("a.png"), b"a".to_vec()),
            (dir.join("out.glb"), b"b".to_vec()),
        ];
        let err = write_all_atomic(&files).unwrap_err().to_string();
        assert!(err.contains("out.glb") && err.contains("folder"), "{err}");
        assert!(!dir.join("a.png").exists());
        assert!(temps_in(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_rename_removes_every_temporary_file_and_new_output() {
        let dir = scratch_dir("rename");
        // The second target's folder is a file, so creating it fails before anything
        // is staged.
        std::fs::write(dir.join("blocker"), b"x").unwrap();
        let files = vec![
            (dir.join("a.png"), b"a".to_vec()),
            (dir.join("blocker/b.png"), b"b".to_vec()),
        ];
        assert!(write_all_atomic(&files).is_err());
        assert!(!dir.join("a.png").exists());
        assert!(temps_in(&dir).is_empty(), "{:?}", temps_in(&dir));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failure_while_staging_in_parallel_discards_every_staged_file() {
        let dir = scratch_dir("staging");
        // A 250-byte name is a legal file name, but its temporary name is too long, so
        // that one file fails to stage while the others stage beside it.
        let long = "x".repeat(250);
        let mut files: Vec<(PathBuf, Vec<u8>)> = (0..8)
            .map(|i| (dir.join(format!("{i}.png")), vec![i as u8; 1 << 16]))
            .collect();
        files.insert(3, (dir.join(&long), b"long".to_vec()));
        let error = write_all_atomic(&files).unwrap_err().to_string();
        assert!(error.contains(&long), "{error}");
        assert!(files.iter().all(|(p, _)| !p.exists()));
        assert!(temps_in(&dir).is_empty(), "{:?}", temps_in(&dir));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_path_given_twice_is_refused_before_anything_is_written() {
        let dir = scratch_dir("twice");
        let files = vec![
            (dir.join("a.png"), b"a".to_vec()),
            (dir.join("a.png"), b"b".to_vec()),
        ];
        let error = write_all_atomic(&files).unwrap_err().to_string();
        assert!(error.contains("written twice"), "{error}");
        assert!(!dir.join("a.png").exists());
        assert!(temps_in(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn stale_temporary_files_of_dead_processes_are_swept() {
        let dir = scratch_dir("sweep");
        // PID 0 never names a user process, so its temporary file is stale; our own and
        // a file that merely looks alike are kept.
        let stale = dir.join(".out.glb.tmp-0");
        let own = dir.join(format!(".out.glb.tmp-{}", std::process::id()));
        let other = dir.join("notes.tmp-12");
        for f in [&stale, &own, &other] {
            std::fs::write(f, b"x").unwrap();
        }
        let removed = sweep_stale_temps(&dir);
        assert_eq!(removed, vec![stale.clone()]);
        assert!(!stale.exists() && own.exists() && other.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
