//! Starting a daemon detached from the terminal: the same program again, as a new process in
//! a session of its own, with no terminal on stdin, stdout or stderr.

use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};

use anyhow::{Context, Result};

use crate::daemon::client::wait_until_ready;
use crate::daemon::runfolder::RunFolder;

/// Starts `itsdem resume NAME --foreground` for `folder` (with `extra` arguments) detached,
/// waits until its socket answers and returns its process id.
pub fn detach(folder: &RunFolder, extra: &[OsString]) -> Result<u32> {
    let exe = std::env::current_exe().context("cannot find this program's path")?;
    let root = folder.dir.parent().context("a run folder has a parent")?;
    let mut command = Command::new(exe);
    command
        .arg("resume")
        .arg(&folder.name)
        .arg("--foreground")
        .arg("--dir")
        .arg(root)
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .current_dir("/");
    // SAFETY: runs in the forked child before exec; setsid is async-signal-safe and the
    // closure allocates nothing.
    unsafe {
        command.pre_exec(|| {
            rustix::process::setsid()?;
            Ok(())
        });
    }
    let mut child = command.spawn().context("cannot start the daemon")?;
    let pid = child.id();
    wait_until_ready(folder, || match child.try_wait() {
        Ok(Some(status)) => Some(format!("exited ({status})")),
        Ok(None) => None,
        Err(e) => Some(format!("cannot be watched ({e})")),
    })?;
    Ok(pid)
}
