//! The folder of one run under the root (`checkpoints/NAME/`): where its files live, the lock
//! that marks a live daemon, and the record of its state that outlives the daemon.

use std::fs::{File, OpenOptions, TryLockError};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

use crate::output;
use crate::protocol::{RunState, RunStatus};

/// Root used when neither `--dir` nor `ITSDEM_HOME` is given.
pub const DEFAULT_ROOT: &str = "checkpoints";
/// Environment variable naming the root.
pub const ROOT_ENV: &str = "ITSDEM_HOME";
pub const LOCK_FILE: &str = "daemon.lock";
pub const RECORD_FILE: &str = "state.json";
pub const LOG_FILE: &str = "daemon.log";
pub const SOCKET_FILE: &str = "control.sock";
/// Longest socket path the kernel takes (`sun_path` is 108 bytes with its terminating NUL).
const MAX_SOCKET_PATH: usize = 107;

/// The root holding the run folders: `--dir`, else `$ITSDEM_HOME`, else `./checkpoints`.
pub fn root(dir: Option<&Path>) -> PathBuf {
    match dir {
        Some(d) => d.to_path_buf(),
        None => std::env::var_os(ROOT_ENV)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(DEFAULT_ROOT)),
    }
}

/// Checks that a run name is usable as a folder name: 1 to 64 of `A-Z a-z 0-9 . _ -`, not
/// starting with `.` or `-`.
pub fn validate_name(name: &str) -> Result<()> {
    let allowed = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-');
    if name.is_empty() || name.len() > 64 {
        bail!("run name {name:?} must have 1 to 64 characters");
    }
    if name.starts_with(['.', '-']) {
        bail!("run name {name:?} must not start with '.' or '-'");
    }
    if let Some(c) = name.chars().find(|&c| !allowed(c)) {
        bail!("run name {name:?} has {c:?}; use letters, digits, '.', '_' and '-'");
    }
    Ok(())
}

/// What a run's folder records about it, rewritten on every state change and checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub name: String,
    pub mixture: String,
    pub seed: u64,
    pub config_hash: String,
    /// Worker threads the daemon uses (None: all cores).
    pub threads: Option<usize>,
    pub checkpoint_every_s: u64,
    /// Step limit given to `run --max-steps`.
    pub max_steps: Option<u64>,
    /// Running or paused while a daemon drives it (or meant to), else finished or stopped.
    pub state: RunState,
    /// Process id of the daemon that wrote the record last (for the log; liveness is the lock).
    pub pid: Option<u32>,
    /// The last status the daemon published.
    pub status: Option<RunStatus>,
}

/// The lock a live daemon holds on its run folder; released when dropped or when the process
/// ends in any way.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

/// One run's folder.
#[derive(Debug, Clone, PartialEq)]
pub struct RunFolder {
    pub name: String,
    pub dir: PathBuf,
}

impl RunFolder {
    /// Creates the folder of a new run; a name already in use is refused.
    pub fn create(root: &Path, name: &str) -> Result<Self> {
        validate_name(name)?;
        std::fs::create_dir_all(root)
            .with_context(|| format!("cannot create the runs folder {}", root.display()))?;
        let dir = root.join(name);
        match std::fs::create_dir(&dir) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => bail!(
                "a run named {name:?} already exists in {}; pick another name with --name",
                root.display()
            ),
            Err(e) => {
                return Err(e).with_context(|| format!("cannot create {}", dir.display()));
            }
        }
        Self::at(dir, name)
    }

    /// The folder of an existing run.
    pub fn open(root: &Path, name: &str) -> Result<Self> {
        validate_name(name)?;
        let dir = root.join(name);
        if !dir.join(RECORD_FILE).is_file() {
            bail!("no run named {name:?} in {}", root.display());
        }
        Self::at(dir, name)
    }

    fn at(dir: PathBuf, name: &str) -> Result<Self> {
        let dir = dir
            .canonicalize()
            .with_context(|| format!("cannot resolve {}", dir.display()))?;
        Ok(RunFolder {
            name: name.to_string(),
            dir,
        })
    }

    /// Every run in the root, by name; a missing root has none.
    pub fn list(root: &Path) -> Result<Vec<Self>> {
        let entries = match std::fs::read_dir(root) {
            Ok(entries) => entries,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(e).with_context(|| format!("cannot list {}", root.display())),
        };
        let mut runs = Vec::new();
        for entry in entries {
            let entry = entry.with_context(|| format!("cannot list {}", root.display()))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if validate_name(&name).is_ok() && entry.path().join(RECORD_FILE).is_file() {
                runs.push(Self::at(entry.path(), &name)?);
            }
        }
        runs.sort_by(|a, b| a.name.cmp(&b.name));
        Ok(runs)
    }

    pub fn config_path(&self) -> PathBuf {
        self.dir.join(output::CONFIG_FILE)
    }

    pub fn log_path(&self) -> PathBuf {
        self.dir.join(LOG_FILE)
    }

    fn lock_path(&self) -> PathBuf {
        self.dir.join(LOCK_FILE)
    }

    /// The control socket: in the run folder, or, when that path is too long for a socket,
    /// in a private folder of this user under the temporary folder, named by the run folder.
    pub fn socket_path(&self) -> PathBuf {
        let in_folder = self.dir.join(SOCKET_FILE);
        if in_folder.as_os_str().len() <= MAX_SOCKET_PATH {
            return in_folder;
        }
        let digest = blake3::hash(self.dir.as_os_str().as_encoded_bytes()).to_hex();
        private_socket_dir().join(format!("{}.sock", &digest[..16]))
    }

    /// Takes the daemon lock. Another holder gets a few retries (a client probing the lock
    /// holds it for an instant) before the run counts as driven by another daemon.
    pub fn lock(&self) -> Result<RunLock> {
        let path = self.lock_path();
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        for _ in 0..40 {
            match file.try_lock() {
                Ok(()) => return Ok(RunLock { _file: file }),
                Err(TryLockError::WouldBlock) => std::thread::sleep(Duration::from_millis(25)),
                Err(TryLockError::Error(e)) => {
                    return Err(e).with_context(|| format!("cannot lock {}", path.display()))
                }
            }
        }
        bail!(
            "run {:?} is already driven by a live daemon (lock {} is held)",
            self.name,
            path.display()
        )
    }

    /// Whether a daemon holds the lock now.
    pub fn is_live(&self) -> bool {
        let Ok(file) = File::open(self.lock_path()) else {
            return false;
        };
        match file.try_lock() {
            Ok(()) => false,
            Err(TryLockError::WouldBlock) => true,
            Err(TryLockError::Error(_)) => false,
        }
    }

    pub fn read_record(&self) -> Result<RunRecord> {
        let path = self.dir.join(RECORD_FILE);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{}: not a valid run record", path.display()))
    }

    pub fn write_record(&self, record: &RunRecord) -> Result<()> {
        let mut text = serde_json::to_string_pretty(record)?;
        text.push('\n');
        output::write_atomic(&self.dir.join(RECORD_FILE), text.as_bytes())
    }

    /// The state to show: a run meant to be running or paused whose daemon is gone is
    /// crashed-resumable.
    pub fn shown_state(&self, record: &RunRecord) -> RunState {
        match record.state {
            RunState::Running | RunState::Paused if !self.is_live() => RunState::CrashedResumable,
            state => state,
        }
    }

    /// The command that resumes this run.
    pub fn resume_command(&self) -> String {
        let root = self.dir.parent().unwrap_or(Path::new("."));
        format!("itsdem resume {} --dir {}", self.name, root.display())
    }
}

/// Seconds since a moment, or None for a moment in the future or unknown.
pub fn age_s(moment: Option<SystemTime>) -> Option<f64> {
    moment.and_then(|m| {
        SystemTime::now()
            .duration_since(m)
            .ok()
            .map(|d| d.as_secs_f64())
    })
}

/// Seconds since the Unix epoch.
pub fn unix_s(moment: SystemTime) -> f64 {
    moment
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn private_socket_dir() -> PathBuf {
    let uid = rustix::process::geteuid().as_raw();
    std::env::temp_dir().join(format!("itsdem-{uid}"))
}

/// Makes sure the folder of a socket exists; the private fallback folder is created with
/// mode 0700 and must belong to this user.
pub fn prepare_socket_dir(socket: &Path) -> Result<()> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt};
    let Some(dir) = socket.parent() else {
        return Ok(());
    };
    if dir != private_socket_dir() {
        return Ok(());
    }
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(e).with_context(|| format!("cannot create {}", dir.display())),
    }
    let meta = std::fs::symlink_metadata(dir)?;
    let uid = rustix::process::geteuid().as_raw();
    if !meta.is_dir() || meta.uid() != uid || meta.mode() & 0o077 != 0 {
        bail!(
            "{} is not a private folder of uid {uid}; remove it",
            dir.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_checked() {
        for good in ["mdc19-s42", "a", "Run_2.b"] {
            assert!(validate_name(good).is_ok(), "{good}");
        }
        for bad in ["", ".hidden", "-x", "a/b", "a b", "..", &"x".repeat(65)] {
            assert!(validate_name(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_name_in_use_is_refused_and_the_lock_is_exclusive() {
        let root = tempfile::tempdir().unwrap();
        let run = RunFolder::create(root.path(), "one").unwrap();
        let again = RunFolder::create(root.path(), "one").unwrap_err();
        assert!(again.to_string().contains("already exists"), "{again}");
        assert!(!run.is_live());
        let lock = run.lock().unwrap();
        assert!(run.is_live());
        assert!(run.lock().is_err());
        drop(lock);
        assert!(!run.is_live());
    }

    #[test]
    fn a_long_folder_gets_a_short_private_socket() {
        let root = tempfile::tempdir().unwrap();
        let deep = root.path().join("d".repeat(100));
        let run = RunFolder::create(&deep, "run").unwrap();
        let socket = run.socket_path();
        assert!(socket.as_os_str().len() <= MAX_SOCKET_PATH);
        assert_eq!(socket, run.socket_path());
        prepare_socket_dir(&socket).unwrap();
    }
}
