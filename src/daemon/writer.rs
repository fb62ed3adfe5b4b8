//! The daemon's disk writer: a thread of its own that writes the checkpoints, history.csv,
//! the run record and the frames in the order the runner queued them. The runner only takes
//! the snapshot (the encoded state and a copy of the history rows), so a slow disk (fsync
//! stalls of seconds under load) never holds up stepping; each write stays atomic, and the
//! runner learns how a checkpoint went through [`Command::Written`].

use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Sender};
use std::thread::JoinHandle;
use std::time::Instant;

use anyhow::{Context, Result};

use crate::daemon::checkpoint;
use crate::daemon::runfolder::{RunFolder, RunRecord};
use crate::daemon::runner::{Command, Reply};
use crate::model::measure::HistoryRow;
use crate::model::view::Frame;
use crate::output;

/// Environment variable naming a file while which the writer holds every checkpoint back
/// (a test's stand-in for a disk that stalls).
pub const HOLD_ENV: &str = "ITSDEM_TEST_HOLD_WRITES";

/// What a failed checkpoint attempt left: the error, and whether the checkpoint file itself
/// was written (history.csv may have failed after it).
#[derive(Debug, Clone)]
pub struct CheckpointFailure {
    pub message: String,
    pub written: bool,
}

/// A checkpoint to write: the encoded state and the history at its step.
pub struct CheckpointJob {
    pub bytes: Vec<u8>,
    pub rows: Vec<HistoryRow>,
    pub step: u64,
    /// What asked for it ("periodic", "save", a signal's name, "final").
    pub why: &'static str,
    /// Who waits for the outcome (`itsdem save`).
    pub reply: Option<Reply>,
    pub queued: Instant,
}

/// How a checkpoint went, sent back to the runner.
#[derive(Debug)]
pub struct Written {
    pub step: u64,
    pub why: &'static str,
    pub result: Result<String, CheckpointFailure>,
    pub reply: Option<Reply>,
}

enum Job {
    Checkpoint(CheckpointJob),
    Record(Box<RunRecord>),
    Frame(Box<Frame>),
}

/// The writer thread and the queue to it.
pub struct Writer {
    jobs: Option<Sender<Job>>,
    thread: Option<JoinHandle<()>>,
}

impl Writer {
    /// Starts the writer of `folder`; checkpoint outcomes go to `done`.
    pub fn start(folder: RunFolder, done: Sender<Command>) -> Result<Self> {
        let (jobs, queue) = mpsc::channel::<Job>();
        let hold = std::env::var_os(HOLD_ENV).map(PathBuf::from);
        let thread = std::thread::Builder::new()
            .name("itsdem-writer".into())
            .spawn(move || {
                for job in queue {
                    match job {
                        Job::Checkpoint(job) => {
                            if let Some(hold) = hold.as_ref().filter(|h| h.exists()) {
                                tracing::info!(
                                    "holding the checkpoint of step {} while {} exists",
                                    job.step,
                                    hold.display()
                                );
                                while hold.exists() {
                                    std::thread::sleep(std::time::Duration::from_millis(20));
                                }
                            }
                            let result = write_checkpoint(&folder.dir, &job);
                            let written = Written {
                                step: job.step,
                                why: job.why,
                                result,
                                reply: job.reply,
                            };
                            // The runner is gone only when the daemon ends.
                            let _ = done.send(Command::Written(Box::new(written)));
                        }
                        Job::Record(record) => {
                            if let Err(e) = folder.write_record(&record) {
                                tracing::error!("cannot write the run record: {e:#}");
                            }
                        }
                        Job::Frame(frame) => {
                            if let Err(e) = output::write_frame(&folder.dir, &frame) {
                                tracing::error!("cannot write frame of step {}: {e:#}", frame.step);
                            }
                        }
                    }
                }
            })
            .context("cannot start the writer thread")?;
        Ok(Writer {
            jobs: Some(jobs),
            thread: Some(thread),
        })
    }

    fn send(&self, job: Job) {
        if let Some(jobs) = &self.jobs {
            // The thread ends only when the queue is closed, so sending cannot fail before.
            let _ = jobs.send(job);
        }
    }

    pub fn checkpoint(&self, job: CheckpointJob) {
        self.send(Job::Checkpoint(job));
    }

    pub fn record(&self, record: RunRecord) {
        self.send(Job::Record(Box::new(record)));
    }

    pub fn frame(&self, frame: Frame) {
        self.send(Job::Frame(Box::new(frame)));
    }

    /// Writes what is queued and ends the thread.
    pub fn finish(&mut self) {
        self.jobs = None;
        if let Some(thread) = self.thread.take() {
            if thread.join().is_err() {
                tracing::error!("the writer thread panicked");
            }
        }
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        self.finish();
    }
}

/// Writes one checkpoint and then history.csv; says which failed.
fn write_checkpoint(dir: &Path, job: &CheckpointJob) -> Result<String, CheckpointFailure> {
    let step = job.step;
    let failed = |written: bool| {
        move |e: anyhow::Error| CheckpointFailure {
            message: if written {
                format!("the checkpoint at step {step} was written, but {e:#}")
            } else {
                format!("the checkpoint at step {step} was not written: {e:#}")
            },
            written,
        }
    };
    let written = checkpoint::write(dir, &job.bytes).map_err(failed(false))?;
    output::write_history(dir, &job.rows)
        .context("history.csv was not updated")
        .map_err(failed(true))?;
    if !written.rotation_problems.is_empty() {
        return Err(failed(true)(anyhow::anyhow!(
            "rotation left older files: {}",
            written.rotation_problems.join("; ")
        )));
    }
    let name = written
        .path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    Ok(format!(
        "checkpoint {name} at step {step} ({:.1} MB in {:.0} ms)",
        job.bytes.len() as f64 / 1e6,
        job.queued.elapsed().as_secs_f64() * 1e3
    ))
}
