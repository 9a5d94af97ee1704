//! Writing outputs: single files and sets of files that appear together or not at all, temporary
//! files that are removed on failure, and stale ones (of killed runs) cleaned or completed.
//!
//! # The commit protocol of an [`OutputSet`]
//! 1. Every file is written to a temporary file beside its target (`.NAME.tmp-PID-N`) and synced.
//!    A failure here removes the temporaries: nothing visible changed.
//! 2. A journal listing the (temporary, target) pairs is written and synced under a temporary
//!    name, then renamed to `.ikseed-commit-PID-N` and the folder synced: the commit point.
//! 3. The temporaries are renamed over their targets, the folder synced, the journal removed.
//!
//! A run killed before the commit point leaves only temporaries, which the next writer to the
//! folder removes; one killed after it leaves a journal, which the next writer completes (it
//! renames the temporaries that remain), so the set ends whole, never half old and half new.
//! Files of a process that is still running are never touched.

use std::ffi::OsString;
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

const JOURNAL_PREFIX: &str = ".ikseed-commit-";
const JOURNAL_MAGIC: &[u8] = b"ikseed-commit-1\0";

/// A file name's bytes (file names never hold a NUL byte, which separates the journal's names).
#[cfg(unix)]
fn name_bytes(name: &std::ffi::OsStr) -> Vec<u8> {
    use std::os::unix::ffi::OsStrExt;
    name.as_bytes().to_vec()
}
#[cfg(not(unix))]
fn name_bytes(name: &std::ffi::OsStr) -> Vec<u8> {
    name.to_string_lossy().into_owned().into_bytes()
}
#[cfg(unix)]
fn name_from_bytes(b: &[u8]) -> OsString {
    use std::os::unix::ffi::OsStrExt;
    std::ffi::OsStr::from_bytes(b).to_os_string()
}
#[cfg(not(unix))]
fn name_from_bytes(b: &[u8]) -> OsString {
    OsString::from(String::from_utf8_lossy(b).into_owned())
}

/// The folder a path's file is in (`.` for a bare file name).
pub fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A fresh temporary name beside `name`: `.NAME.tmp-PID-N`.
fn temp_name(name: &std::ffi::OsStr) -> OsString {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut s = OsString::from(".");
    s.push(name);
    s.push(format!(".tmp-{}-{n}", std::process::id()));
    s
}

/// The process id of an ikseed temporary or journal name, or `None` for any other name.
fn owner_pid(name: &std::ffi::OsStr) -> Option<u32> {
    let name = name.to_str().map(str::to_owned).unwrap_or_else(|| name.to_string_lossy().into_owned());
    if !name.starts_with('.') {
        return None;
    }
    let tail = if let Some(at) = name.rfind(".tmp-") { &name[at + 5..] } else { name.strip_prefix(JOURNAL_PREFIX)? };
    let (pid, n) = tail.split_once('-')?;
    if pid.is_empty() || n.is_empty() || !n.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Whether a process is running (on systems without `/proc`, every process is taken to be).
fn process_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    let proc = Path::new("/proc");
    !proc.is_dir() || proc.join(pid.to_string()).exists()
}

/// Syncs a folder's entries to disk (renames are durable after it); a no-op where folders cannot
/// be opened.
pub fn sync_dir(dir: &Path) -> io::Result<()> {
    #[cfg(unix)]
    {
        File::open(dir)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

/// What [`recover`] did in a folder.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Recovery {
    /// Output sets of killed runs that were completed (their journals).
    pub completed: Vec<PathBuf>,
    /// Temporary files of killed runs that were removed.
    pub removed: Vec<PathBuf>,
}

/// Completes the output sets and removes the temporary files that killed ikseed runs left in
/// `dir` (see the module documentation). Files of running processes are left alone.
pub fn recover(dir: &Path) -> io::Result<Recovery> {
    recover_with(dir, &process_alive)
}

/// [`recover`] with a given test of which processes run.
fn recover_with(dir: &Path, alive: &dyn Fn(u32) -> bool) -> io::Result<Recovery> {
    let mut out = Recovery::default();
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(e),
    };
    let mut journals = Vec::new();
    let mut temps = Vec::new();
    for entry in entries {
        let entry = entry?;
        let name = entry.file_name();
        let Some(pid) = owner_pid(&name) else { continue };
        if alive(pid) || !entry.file_type()?.is_file() {
            continue;
        }
        let is_journal = name.to_str().is_some_and(|n| n.starts_with(JOURNAL_PREFIX) && !n.contains(".tmp-"));
        if is_journal { journals.push(entry.path()) } else { temps.push(entry.path()) }
    }
    journals.sort();
    for journal in journals {
        let bytes = fs::read(&journal)?;
        // Only a journal that was written whole is renamed into place; anything else is not ours.
        let Some(body) = bytes.strip_prefix(JOURNAL_MAGIC) else { continue };
        let fields: Vec<&[u8]> = body.split(|&c| c == 0).filter(|f| !f.is_empty()).collect();
        for pair in fields.chunks_exact(2) {
            let (tmp, target) = (dir.join(name_from_bytes(pair[0])), dir.join(name_from_bytes(pair[1])));
            if tmp.is_file() {
                fs::rename(&tmp, &target)?;
            }
            temps.retain(|t| t != &tmp);
        }
        sync_dir(dir)?;
        fs::remove_file(&journal)?;
        out.completed.push(journal);
    }
    for t in temps {
        match fs::remove_file(&t) {
            Ok(()) => out.removed.push(t),
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
    }
    if !out.completed.is_empty() || !out.removed.is_empty() {
        sync_dir(dir)?;
    }
    Ok(out)
}

/// An error of a write, naming the path it concerns.
#[derive(Debug)]
pub struct WriteError {
    /// The file or folder.
    pub path: PathBuf,
    /// What failed.
    pub error: io::Error,
}

impl std::fmt::Display for WriteError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot write {}: {}", self.path.display(), self.error)
    }
}

impl std::error::Error for WriteError {}

fn werr(path: &Path) -> impl FnOnce(io::Error) -> WriteError + '_ {
    move |error| WriteError { path: path.to_path_buf(), error }
}

/// Creates `dir` (and its parents) if needed and checks, by creating and removing a temporary
/// file in it, that files can be written there: for a command to find an unwritable output folder
/// before its work, not after.
pub fn check_writable(dir: &Path) -> Result<(), WriteError> {
    if dir.exists() && !dir.is_dir() {
        return Err(WriteError { path: dir.to_path_buf(), error: io::Error::other("it is a file, not a folder") });
    }
    fs::create_dir_all(dir).map_err(werr(dir))?;
    let probe = dir.join(temp_name(std::ffi::OsStr::new("ikseed-probe")));
    File::create_new(&probe).map_err(werr(dir))?;
    fs::remove_file(&probe).map_err(werr(dir))
}

/// A file being written under a temporary name beside its target, for outputs written in pieces
/// (a map build streams hundreds of megabytes). [`StagedFile::persist`] syncs it and renames it
/// over the target; dropping it unpersisted removes it.
#[derive(Debug)]
pub struct StagedFile {
    file: Option<File>,
    tmp: PathBuf,
    target: PathBuf,
}

impl StagedFile {
    /// Starts a file that will replace `target`, after removing the temporaries that killed runs
    /// left beside it. The folder is created if needed.
    pub fn create(target: &Path) -> Result<StagedFile, WriteError> {
        let dir = parent_dir(target);
        let name = target.file_name().ok_or_else(|| WriteError {
            path: target.to_path_buf(),
            error: io::Error::other("it is not a file name"),
        })?;
        if target.is_dir() {
            return Err(WriteError { path: target.to_path_buf(), error: io::Error::other("it is a folder") });
        }
        fs::create_dir_all(&dir).map_err(werr(&dir))?;
        recover(&dir).map_err(werr(&dir))?;
        let tmp = dir.join(temp_name(name));
        let file = File::create_new(&tmp).map_err(werr(target))?;
        Ok(StagedFile { file: Some(file), tmp, target: target.to_path_buf() })
    }

    /// The open temporary file.
    pub fn file(&mut self) -> &mut File {
        self.file.as_mut().expect("a staged file is open until persisted")
    }

    /// The temporary file's path.
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// Syncs the file and renames it over the target, then syncs the folder.
    pub fn persist(mut self) -> Result<(), WriteError> {
        let file = self.file.take().expect("a staged file is open until persisted");
        file.sync_all().map_err(werr(&self.target))?;
        drop(file);
        fs::rename(&self.tmp, &self.target).map_err(werr(&self.target))?;
        sync_dir(&parent_dir(&self.target)).map_err(werr(&self.target))
    }
}

impl Write for StagedFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file().write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file().flush()
    }
}

impl Drop for StagedFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// Writes one file atomically: a reader sees the old file or the new one, never a part; a failure
/// leaves the old one as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let name = path
        .file_name()
        .ok_or_else(|| WriteError { path: path.to_path_buf(), error: io::Error::other("it is not a file name") })?;
    let mut set = OutputSet::new(parent_dir(path));
    set.add(name, bytes);
    set.commit()
}

/// A set of files in one folder that are written together or not at all (see the module
/// documentation for the protocol).
///
/// ```
/// let dir = tempfile::tempdir()?;
/// let mut set = ikseed_fs::OutputSet::new(dir.path().join("out"));
/// set.add("seeds.json", b"{}").add("history.csv", b"generation,best_fitness\n");
/// set.commit()?;
/// assert_eq!(std::fs::read(dir.path().join("out/seeds.json"))?, b"{}");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct OutputSet {
    dir: PathBuf,
    files: Vec<(OsString, Vec<u8>)>,
}

impl OutputSet {
    /// An empty set of files for `dir` (created on commit if needed).
    pub fn new(dir: impl Into<PathBuf>) -> OutputSet {
        OutputSet { dir: dir.into(), files: Vec::new() }
    }

    /// Adds a file, by its name in the folder.
    pub fn add(&mut self, name: impl Into<OsString>, bytes: impl Into<Vec<u8>>) -> &mut OutputSet {
        self.files.push((name.into(), bytes.into()));
        self
    }

    /// The paths the set writes, in order.
    pub fn paths(&self) -> Vec<PathBuf> {
        self.files.iter().map(|(n, _)| self.dir.join(n)).collect()
    }

    /// Writes the set (see the module documentation).
    pub fn commit(&self) -> Result<(), WriteError> {
        self.commit_inner(usize::MAX)
    }

    /// Commits, but aborts the process after `renames` renames: for tests of what a killed run
    /// leaves (they run it in a child process).
    #[doc(hidden)]
    pub fn commit_then_abort_after(&self, renames: usize) -> Result<(), WriteError> {
        self.commit_inner(renames)
    }

    fn commit_inner(&self, abort_after: usize) -> Result<(), WriteError> {
        let dir = &self.dir;
        for (i, (name, _)) in self.files.iter().enumerate() {
            let path = dir.join(name);
            let bad = |why: &str| Err(WriteError { path: path.clone(), error: io::Error::other(why.to_string()) });
            if Path::new(name).file_name() != Some(name.as_os_str()) {
                return bad("it is not a file name in the output folder");
            }
            if self.files[..i].iter().any(|(n, _)| n == name) {
                return bad("it is in the output set twice");
            }
            if path.is_dir() {
                return bad("it is a folder");
            }
        }
        if dir.exists() && !dir.is_dir() {
            return Err(WriteError { path: dir.clone(), error: io::Error::other("it is a file, not a folder") });
        }
        fs::create_dir_all(dir).map_err(werr(dir))?;
        recover(dir).map_err(werr(dir))?;
        // 1. The temporaries.
        let mut temps: Vec<PathBuf> = Vec::with_capacity(self.files.len());
        let cleanup = |temps: &[PathBuf]| {
            for t in temps {
                let _ = fs::remove_file(t);
            }
        };
        for (name, bytes) in &self.files {
            let tmp = dir.join(temp_name(name));
            let target = dir.join(name);
            let written = (|| {
                let mut f = File::create_new(&tmp)?;
                temps.push(tmp.clone());
                f.write_all(bytes)?;
                f.sync_all()
            })();
            if let Err(error) = written {
                cleanup(&temps);
                return Err(WriteError { path: target, error });
            }
        }
        // 2. The journal (not needed for one file: one rename is atomic).
        let journal = if self.files.len() > 1 {
            let name = format!("{JOURNAL_PREFIX}{}-{}", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed));
            let path = dir.join(&name);
            let jtmp = dir.join(temp_name(std::ffi::OsStr::new(&name)));
            let mut body = JOURNAL_MAGIC.to_vec();
            for ((name, _), tmp) in self.files.iter().zip(&temps) {
                body.extend(name_bytes(tmp.file_name().expect("a temporary's name")));
                body.push(0);
                body.extend(name_bytes(name));
                body.push(0);
            }
            let written = (|| {
                let mut f = File::create_new(&jtmp)?;
                f.write_all(&body)?;
                f.sync_all()?;
                fs::rename(&jtmp, &path)?;
                sync_dir(dir)
            })();
            if let Err(error) = written {
                let _ = fs::remove_file(&jtmp);
                let _ = fs::remove_file(&path);
                cleanup(&temps);
                return Err(WriteError { path: dir.clone(), error });
            }
            Some(path)
        } else {
            None
        };
        // 3. The renames.
        for (i, ((name, _), tmp)) in self.files.iter().zip(&temps).enumerate() {
            if i == abort_after {
                std::process::abort();
            }
            let target = dir.join(name);
            if let Err(error) = fs::rename(tmp, &target) {
                return Err(match journal {
                    // Past the commit point: the journal stays, for the next writer to finish.
                    Some(_) if i > 0 => WriteError {
                        path: target,
                        error: io::Error::other(format!(
                            "{error}; the set is completed by the next ikseed run that writes to {}",
                            dir.display()
                        )),
                    },
                    _ => {
                        if let Some(j) = &journal {
                            let _ = fs::remove_file(j);
                        }
                        cleanup(&temps);
                        WriteError { path: target, error }
                    }
                });
            }
        }
        sync_dir(dir).map_err(werr(dir))?;
        if let Some(j) = journal {
            fs::remove_file(&j).map_err(werr(&j))?;
            sync_dir(dir).map_err(werr(dir))?;
        }
        Ok(())
    }
}

/// The 64-bit FNV-1a hash of some bytes: stable across runs, platforms and versions, for cache
/// keys and fingerprints.
pub fn fnv1a64(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn owner_pids_are_read_from_our_names_only() {
        let o = |s: &str| owner_pid(std::ffi::OsStr::new(s));
        assert_eq!(o(".seeds.json.tmp-123-4"), Some(123));
        assert_eq!(o(".a.tmp-b.tmp-77-0"), Some(77));
        assert_eq!(o(".ikseed-commit-9-1"), Some(9));
        assert_eq!(o(".ikseed-commit-9-1.tmp-9-2"), Some(9));
        for s in
            ["seeds.json", ".seeds.json", ".x.tmp-", ".x.tmp-1", ".x.tmp-1-", ".x.tmp-a-1", "x.tmp-1-2", ".x.tmp-1-2a"]
        {
            assert_eq!(o(s), None, "{s}");
        }
        assert_eq!(fnv1a64(*b"a"), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn a_set_replaces_all_its_files_and_leaves_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut set = OutputSet::new(d);
        set.add("a", "1").add("b", "1");
        set.commit().unwrap();
        let mut set = OutputSet::new(d);
        set.add("a", "2").add("b", "2");
        set.commit().unwrap();
        assert_eq!(names(d), ["a", "b"]);
        assert_eq!((fs::read(d.join("a")).unwrap(), fs::read(d.join("b")).unwrap()), (b"2".to_vec(), b"2".to_vec()));
        // A target that is a folder is found before anything is written.
        fs::create_dir(d.join("c")).unwrap();
        let mut set = OutputSet::new(d);
        set.add("a", "3").add("c", "3");
        let e = set.commit().unwrap_err().to_string();
        assert!(e.contains("c: it is a folder"), "{e}");
        assert_eq!(fs::read(d.join("a")).unwrap(), b"2");
        // Names that leave the folder, or repeat, are refused.
        for bad in [vec!["../x"], vec!["sub/x"], vec!["x", "x"], vec![""]] {
            let mut set = OutputSet::new(d);
            for n in bad {
                set.add(n, "z");
            }
            assert!(set.commit().is_err());
        }
        assert_eq!(names(d), ["a", "b", "c"]);
    }

    #[test]
    fn a_killed_commit_is_completed_by_the_next_writer_and_stale_temporaries_removed() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut set = OutputSet::new(d);
        set.add("a", "old").add("b", "old");
        set.commit().unwrap();
        // What a run killed after its first rename leaves: the journal, one renamed file, one
        // temporary; plus a temporary of a run killed before its commit point.
        let pid = 4_000_000_000u32;
        fs::write(d.join("a"), "new").unwrap();
        fs::write(d.join(format!(".b.tmp-{pid}-2")), "new").unwrap();
        fs::write(d.join(format!(".big.ikmap.tmp-{pid}-3")), "partial").unwrap();
        let mut journal = JOURNAL_MAGIC.to_vec();
        journal.extend(format!(".a.tmp-{pid}-1\0a\0.b.tmp-{pid}-2\0b\0").bytes());
        fs::write(d.join(format!(".ikseed-commit-{pid}-0")), journal).unwrap();
        // A running process's files are left alone.
        let mine = format!(".c.tmp-{}-99", std::process::id());
        fs::write(d.join(&mine), "busy").unwrap();
        let r = recover_with(d, &|p| p != pid).unwrap();
        assert_eq!(r.completed.len(), 1);
        assert_eq!(r.removed, [d.join(format!(".big.ikmap.tmp-{pid}-3"))]);
        assert_eq!(names(d), [mine.as_str(), "a", "b"]);
        assert_eq!(fs::read(d.join("b")).unwrap(), b"new");
    }

    #[test]
    fn staged_files_persist_or_vanish() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("m.ikmap");
        {
            let mut s = StagedFile::create(&target).unwrap();
            s.write_all(b"half").unwrap();
            assert!(s.temp_path().exists());
        }
        assert!(names(dir.path()).is_empty());
        let mut s = StagedFile::create(&target).unwrap();
        s.write_all(b"whole").unwrap();
        s.persist().unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"whole");
        assert_eq!(names(dir.path()), ["m.ikmap"]);
    }

    #[test]
    fn writability_is_checked_up_front() {
        let dir = tempfile::tempdir().unwrap();
        check_writable(&dir.path().join("new/sub")).unwrap();
        assert!(dir.path().join("new/sub").is_dir());
        assert!(names(&dir.path().join("new/sub")).is_empty());
        fs::write(dir.path().join("f"), "").unwrap();
        let e = check_writable(&dir.path().join("f")).unwrap_err().to_string();
        assert!(e.contains("it is a file, not a folder"), "{e}");
    }
}
