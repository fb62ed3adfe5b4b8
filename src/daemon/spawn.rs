//! Starting a daemon detached from the terminal: the same program again, as a new process in
//! a session of its own, with no terminal on stdin, stdout or stderr, handed the run's lock.

use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};

use anyhow::{Context, Result};

use crate::daemon::client::{wait_until_ready, Ready};
use crate::daemon::runfolder::{RunFolder, RunLock};
use crate::protocol::RunState;

/// How a detached daemon came up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Started {
    /// It answers on its socket: its process id.
    Running(u32),
    /// It ended successfully before answering (a run of a few steps): the run's state.
    AlreadyEnded(RunState),
}

/// Starts `itsdem resume NAME --foreground` for `folder` (with `extra` arguments) detached,
/// handing it `lock` (the child inherits the lock's descriptor, so the run is never without
/// its lock between this process and the daemon), and waits until its socket answers.
pub fn detach(folder: &RunFolder, extra: &[OsString], lock: RunLock) -> Result<Started> {
    let exe = std::env::current_exe().context("cannot find this program's path")?;
    let root = folder.dir.parent().context("a run folder has a parent")?;
    let fd = lock.raw_fd();
    let mut command = Command::new(exe);
    command
        .arg("resume")
        .arg(&folder.name)
        .arg("--foreground")
        .arg("--lock-fd")
        .arg(fd.to_string())
        .arg("--dir")
        .arg(root)
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .current_dir("/");
    // SAFETY: runs in the forked child before exec; setsid and fcntl are async-signal-safe
    // and the closure allocates nothing. The lock's descriptor is open (the parent drops it
    // only after the spawn), so borrowing it for the call is sound; clearing FD_CLOEXEC keeps
    // it (same number) open across exec.
    unsafe {
        command.pre_exec(move || {
            rustix::process::setsid()?;
            let lock = std::os::fd::BorrowedFd::borrow_raw(fd);
            rustix::io::fcntl_setfd(lock, rustix::io::FdFlags::empty())?;
            Ok(())
        });
    }
    let mut child = command.spawn().context("cannot start the daemon")?;
    // The child holds the lock through its copy of the descriptor from here on.
    drop(lock);
    let pid = child.id();
    let ready = wait_until_ready(folder, || match child.try_wait() {
        Ok(Some(status)) if status.success() => Some(Ok(())),
        Ok(Some(status)) => Some(Err(format!("exited ({status})"))),
        Ok(None) => None,
        Err(e) => Some(Err(format!("cannot be watched ({e})"))),
    })?;
    Ok(match ready {
        Ready::Answering => Started::Running(pid),
        Ready::Ended => {
            let record = folder.read_record()?;
            Started::AlreadyEnded(folder.shown_state(&record))
        }
    })
}
