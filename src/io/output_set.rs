//! A run's output folder, written as one set.
//!
//! Every file of a run goes into a hidden work folder beside the output folder
//! (`.NAME.partial-PID`); [`OutputSet::commit`] writes the set's manifest
//! ([`MANIFEST`], listing its files) and swaps the work folder into place. The previous set in
//! that folder, if any, goes as a whole: a `--linear-only` atlas after a nonlinear one leaves
//! no old `class.png`, a smaller dataset's replay no old `frf-3.png`. Entries of the folder
//! that the previous set did not write (shard folders, a user's notes) are carried over.
//!
//! A run that fails drops its work folder (`Drop`); one stopped by SIGINT/SIGTERM removes it in
//! the signal handler; one killed outright leaves it, and the next run into the same folder
//! removes it (its process is gone). The swap itself is two renames: there is no moment when
//! the folder holds a mix of two runs.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{bail, Context, Result};

use crate::error::InputError;

/// The file in every output folder that lists the files of its set; written last.
pub const MANIFEST: &str = ".pantoscope-manifest.json";

/// Work folders of this process not yet committed, for the signal handler.
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Install the SIGINT/SIGTERM handler once: remove pending work folders, exit 130.
fn install_handler() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            if let Ok(p) = PENDING.lock() {
                for d in p.iter() {
                    let _ = std::fs::remove_dir_all(d);
                }
            }
            eprintln!("pantoscope: interrupted; no output written");
            std::process::exit(130);
        });
    });
}

fn pid_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}

/// The PID in a name ending `-PID`, if any.
fn pid_of(name: &str) -> Option<u32> {
    name.rsplit_once('-').and_then(|(_, p)| p.parse().ok())
}

/// Remove what dead runs left: `.NAME.partial-PID` / `.NAME.old-PID` folders beside `out`, and
/// `.FILE.tmp-PID` files inside it.
fn clean_stale(parent: &Path, name: &str, out: &Path) {
    let prefixes = [format!(".{name}.partial-"), format!(".{name}.old-")];
    if let Ok(rd) = std::fs::read_dir(parent) {
        for e in rd.flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            if prefixes.iter().any(|p| n.starts_with(p.as_str())) && pid_of(&n).is_some_and(|p| !pid_alive(p)) {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    if let Ok(rd) = std::fs::read_dir(out) {
        for e in rd.flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            if n.starts_with('.') && n.contains(".tmp-") && pid_of(&n).is_some_and(|p| !pid_alive(p)) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// The files a committed set lists (empty for a folder without a manifest).
pub fn manifest_files(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join(MANIFEST))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["files"].as_array().map(|a| a.iter().filter_map(|f| f.as_str().map(String::from)).collect()))
        .unwrap_or_default()
}

/// The SHA-256 of bytes, as lowercase hex (what `sha256sum` prints).
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    format!("{:x}", sha2::Sha256::digest(bytes))
}

fn sha256_file(path: &Path) -> Result<String> {
    use sha2::Digest;
    let mut h = sha2::Sha256::new();
    let mut f = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    std::io::copy(&mut f, &mut h).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(format!("{:x}", h.finalize()))
}

/// The SHA-256 the manifest of the set in `dir` records for its file `name`: `Err` when the
/// folder has no readable manifest, `Ok(None)` when the manifest does not list the file.
pub fn manifest_sha256(dir: &Path, name: &str) -> std::result::Result<Option<String>, String> {
    let text = std::fs::read_to_string(dir.join(MANIFEST))
        .map_err(|e| format!("{}: no manifest {MANIFEST} ({e}): not a set written by pantoscope", dir.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}/{MANIFEST} is not valid JSON: {e}", dir.display()))?;
    Ok(v["sha256"][name].as_str().map(String::from))
}

/// An output folder being written.
pub struct OutputSet {
    out: PathBuf,
    work: PathBuf,
    committed: bool,
}

impl OutputSet {
    /// Start a set that will replace the one in `out` (created on commit if missing).
    pub fn begin(out: &Path) -> Result<OutputSet> {
        let abs = std::path::absolute(out).with_context(|| format!("{}: not a usable path", out.display()))?;
        let abs = normalise(&abs);
        // A link is followed: the set is written where it points and the link stays a link
        // (swapping the link itself for a folder would strand the old set and a user's files
        // behind it).
        let abs = match std::fs::symlink_metadata(&abs) {
            Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(&abs).map_err(|e| {
                InputError(format!("--out {}: a link that does not resolve ({e}): expected a folder", out.display()))
            })?,
            _ => abs,
        };
        let (Some(parent), Some(name)) = (abs.parent(), abs.file_name()) else {
            bail!(InputError(format!("--out {}: expected a folder of its own, not a root", out.display())));
        };
        if let Ok(cwd) = std::env::current_dir() {
            if cwd.starts_with(&abs) {
                bail!(InputError(format!(
                    "--out {}: the current folder (or one above it) would be replaced: expected a folder of its own",
                    out.display()
                )));
            }
        }
        if abs.exists() && !abs.is_dir() {
            bail!(InputError(format!("--out {}: exists and is not a folder", out.display())));
        }
        if abs.is_dir() {
            // A folder this user cannot write would be swapped away and its old set left
            // behind undeletable: refused before anything is written.
            let probe = abs.join(format!(".pantoscope-probe-{}", std::process::id()));
            match std::fs::File::create(&probe) {
                Ok(_) => {
                    let _ = std::fs::remove_file(&probe);
                }
                Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => bail!(InputError(format!(
                    "--out {}: the folder is not writable by this user ({e}): expected a folder you can write, or a new name",
                    out.display()
                ))),
                Err(_) => {}
            }
        }
        let name = name.to_string_lossy().into_owned();
        std::fs::create_dir_all(parent).with_context(|| format!("cannot create {}", parent.display()))?;
        clean_stale(parent, &name, &abs);
        let work = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if work.exists() {
            std::fs::remove_dir_all(&work).with_context(|| format!("cannot clear {}", work.display()))?;
        }
        std::fs::create_dir(&work).with_context(|| format!("cannot create {}", work.display()))?;
        install_handler();
        PENDING.lock().expect("pending list").push(work.clone());
        Ok(OutputSet { out: abs, work, committed: false })
    }

    /// Where the run writes its files.
    pub fn dir(&self) -> &Path {
        &self.work
    }

    /// Write the manifest and swap the set into place.
    pub fn commit(mut self) -> Result<()> {
        let mut files: Vec<String> = walk(&self.work)?;
        files.sort();
        let mut sha256 = serde_json::Map::new();
        for f in &files {
            sha256.insert(f.clone(), serde_json::json!(sha256_file(&self.work.join(f))?));
        }
        super::write_json(
            &self.work.join(MANIFEST),
            &serde_json::json!({ "pantoscope_version": crate::VERSION, "files": files, "sha256": sha256 }),
        )?;
        if self.out.exists() {
            // Carry over what the previous set did not write; the new set wins a name clash.
            let previous = manifest_files(&self.out);
            for e in std::fs::read_dir(&self.out).with_context(|| format!("cannot read {}", self.out.display()))? {
                let e = e?;
                let n = e.file_name().to_string_lossy().into_owned();
                let ours = n == MANIFEST || previous.iter().any(|f| f == &n || f.starts_with(&format!("{n}/")));
                let stale_tmp = n.starts_with('.') && n.contains(".tmp-");
                if !ours && !stale_tmp && !self.work.join(&n).exists() {
                    std::fs::rename(e.path(), self.work.join(&n))
                        .with_context(|| format!("cannot carry {} over", e.path().display()))?;
                }
            }
            let old = self.out.with_file_name(format!(
                ".{}.old-{}",
                self.out.file_name().expect("checked").to_string_lossy(),
                std::process::id()
            ));
            std::fs::rename(&self.out, &old).with_context(|| format!("cannot move {} aside", self.out.display()))?;
            std::fs::rename(&self.work, &self.out)
                .with_context(|| format!("cannot move the new outputs into {}", self.out.display()))?;
            let _ = std::fs::remove_dir_all(&old);
        } else {
            std::fs::rename(&self.work, &self.out).with_context(|| format!("cannot create {}", self.out.display()))?;
        }
        self.committed = true;
        forget(&self.work);
        Ok(())
    }
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.work);
            forget(&self.work);
        }
    }
}

fn forget(work: &Path) {
    if let Ok(mut p) = PENDING.lock() {
        p.retain(|d| d != work);
    }
}

/// Relative paths of every file below `dir` (`a/b.png` for nested ones).
fn walk(dir: &Path) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let here = dir.join(&rel);
        for e in std::fs::read_dir(&here).with_context(|| format!("cannot read {}", here.display()))? {
            let e = e?;
            let r = rel.join(e.file_name());
            if e.file_type()?.is_dir() {
                stack.push(r);
            } else {
                out.push(r.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    Ok(out)
}

/// `a/./b/../c` -> `a/c`, without touching the file system (the folder may not exist yet).
fn normalise(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            std::path::Component::CurDir => {}
            std::path::Component::ParentDir => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
}
