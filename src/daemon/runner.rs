//! The stepping loop of a daemon, on a thread of its own: steps the simulation in short
//! chunks, takes commands between chunks, publishes its status without ever waiting for a
//! client, and checkpoints on time, on request and at the end.

use std::path::Path;
use std::sync::mpsc::{Receiver, TryRecvError};
use std::sync::{Arc, RwLock};
use std::time::{Duration, Instant, SystemTime};

use anyhow::{Context, Result};
use tokio::sync::{oneshot, watch};

use crate::config::Config;
use crate::daemon::checkpoint;
use crate::daemon::runfolder::{age_s, RunFolder, RunRecord};
use crate::model::measure::HistoryRow;
use crate::model::Simulation;
use crate::output;
use crate::protocol::{CrackMap, RunState, RunStatus};
use crate::simulate;

/// The answer to a command: what was done, or why not.
pub type Reply = oneshot::Sender<Result<String, String>>;

/// What the server (or a signal) asks of the runner.
#[derive(Debug)]
pub enum Command {
    Pause(Reply),
    Continue(Reply),
    Save(Reply),
    Stop(Reply),
    CrackMap(oneshot::Sender<CrackMap>),
    /// Write a checkpoint and go on (SIGHUP, SIGUSR1, SIGUSR2: the signal's name).
    Checkpoint(&'static str),
    /// Write a checkpoint and end the daemon, leaving the run resumable (SIGTERM, SIGINT).
    Shutdown(&'static str),
}

/// The latest status, as published after every chunk of steps.
#[derive(Debug, Clone)]
pub struct Live {
    pub status: RunStatus,
    pub last_checkpoint: Option<SystemTime>,
}

/// What a failed checkpoint attempt left: the error, and whether the checkpoint file itself
/// was written (the history or the record may have failed after it).
#[derive(Debug)]
struct CheckpointFailure {
    message: String,
    written: bool,
}

impl Live {
    /// The status with the checkpoint age as of now.
    pub fn status_now(&self) -> RunStatus {
        RunStatus {
            last_checkpoint_age_s: age_s(self.last_checkpoint),
            ..self.status.clone()
        }
    }
}

/// The run's history rows, appended by the runner and read by the clients' tasks.
pub type SharedHistory = Arc<RwLock<Vec<HistoryRow>>>;

/// How a daemon's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The test ended by itself (stop rule, max steps or travel).
    Finished,
    /// Stopped by its user.
    Stopped,
    /// The daemon was asked to exit; the run is resumable.
    Interrupted,
}

/// Wall time one chunk of steps aims at: short enough that commands are answered at once.
const CHUNK_TARGET: Duration = Duration::from_millis(20);

pub struct Runner {
    sim: Simulation,
    folder: RunFolder,
    config: Config,
    record: RunRecord,
    commands: Receiver<Command>,
    live: watch::Sender<Live>,
    history: SharedHistory,
    checkpoint_every: Duration,
    /// Stepping wall time over all daemons of the run (s).
    wall_s: f64,
    paused: bool,
    chunk: u64,
    steps_per_s: f64,
    last_checkpoint: Option<SystemTime>,
    /// Why the last checkpoint attempt failed (None once one succeeds).
    last_checkpoint_error: Option<String>,
    next_checkpoint: Instant,
    /// The reply to a stop command, sent once the run is checkpointed.
    stop_reply: Option<Reply>,
}

/// Everything a runner starts from.
pub struct RunnerSetup {
    pub sim: Simulation,
    pub folder: RunFolder,
    pub config: Config,
    pub record: RunRecord,
    pub wall_s: f64,
    pub last_checkpoint: Option<SystemTime>,
    pub checkpoint_every: Duration,
}

impl Runner {
    /// A runner and the channels the server reads: its first status and its history.
    pub fn new(
        setup: RunnerSetup,
        commands: Receiver<Command>,
    ) -> (Self, watch::Receiver<Live>, SharedHistory) {
        let history: SharedHistory = Arc::new(RwLock::new(setup.sim.history().to_vec()));
        let paused = setup.record.state == RunState::Paused;
        let mut record = setup.record;
        record.state = if paused {
            RunState::Paused
        } else {
            RunState::Running
        };
        let first = Live {
            status: status_of(
                &setup.sim,
                &record,
                setup.wall_s,
                0.0,
                setup.last_checkpoint,
            ),
            last_checkpoint: setup.last_checkpoint,
        };
        let (live, receiver) = watch::channel(first);
        let runner = Runner {
            sim: setup.sim,
            folder: setup.folder,
            config: setup.config,
            record,
            commands,
            live,
            history: history.clone(),
            checkpoint_every: setup.checkpoint_every,
            wall_s: setup.wall_s,
            paused,
            chunk: 50,
            steps_per_s: 0.0,
            last_checkpoint: setup.last_checkpoint,
            last_checkpoint_error: None,
            next_checkpoint: Instant::now() + setup.checkpoint_every,
            stop_reply: None,
        };
        (runner, receiver, history)
    }

    fn state(&self) -> RunState {
        if self.paused {
            RunState::Paused
        } else {
            RunState::Running
        }
    }

    /// Steps the run until it finishes, is stopped or is asked to exit, then writes its
    /// final checkpoint and files.
    pub fn run(mut self) -> Result<Outcome> {
        self.save_record()?;
        output::write_geometry(&self.folder.dir, &self.sim.geometry())?;
        let outcome = self.step_until_end();
        self.finish(outcome)?;
        Ok(outcome)
    }

    fn step_until_end(&mut self) -> Outcome {
        loop {
            if let Some(outcome) = self.take_commands() {
                return outcome;
            }
            if self.paused {
                continue;
            }
            if self.sim.is_finished() {
                return Outcome::Finished;
            }
            self.step_chunk();
            if Instant::now() >= self.next_checkpoint {
                // A failure waits a whole period like a success: a full disk or a folder in
                // the way is not fixed by retrying every chunk, and each retry costs space.
                self.next_checkpoint = Instant::now() + self.checkpoint_every;
                if let Err(e) = self.checkpoint() {
                    tracing::error!(
                        "periodic checkpoint failed (next attempt in {}s): {}",
                        self.checkpoint_every.as_secs(),
                        e.message
                    );
                }
            }
        }
    }

    /// Carries out pending commands; while paused, waits for one.
    fn take_commands(&mut self) -> Option<Outcome> {
        loop {
            let command = if self.paused {
                match self.commands.recv() {
                    Ok(c) => c,
                    Err(_) => return Some(Outcome::Interrupted),
                }
            } else {
                match self.commands.try_recv() {
                    Ok(c) => c,
                    Err(TryRecvError::Empty) => return None,
                    Err(TryRecvError::Disconnected) => return Some(Outcome::Interrupted),
                }
            };
            if let Some(outcome) = self.handle(command) {
                return Some(outcome);
            }
            if self.paused {
                return None;
            }
        }
    }

    fn handle(&mut self, command: Command) -> Option<Outcome> {
        let reply = |to: Reply, answer: Result<String, String>| {
            let _ = to.send(answer);
        };
        match command {
            Command::Pause(to) => {
                let answer = if self.sim.is_finished() {
                    Err("the run has finished".into())
                } else if self.paused {
                    Ok(format!("already paused at step {}", self.sim.steps()))
                } else {
                    self.set_paused(true);
                    Ok(format!("paused at step {}", self.sim.steps()))
                };
                reply(to, answer);
            }
            Command::Continue(to) => {
                let answer = if self.paused {
                    self.set_paused(false);
                    Ok(format!("continuing from step {}", self.sim.steps()))
                } else {
                    Ok(format!("already running, at step {}", self.sim.steps()))
                };
                reply(to, answer);
            }
            Command::Save(to) => {
                let answer = self.checkpoint().map_err(|e| e.message);
                reply(to, answer);
            }
            Command::Stop(to) => {
                tracing::info!("stop requested at step {}", self.sim.steps());
                self.stop_reply = Some(to);
                return Some(Outcome::Stopped);
            }
            Command::CrackMap(to) => {
                let _ = to.send(CrackMap::of(&self.sim));
            }
            Command::Checkpoint(signal) => {
                tracing::info!("{signal}: writing a checkpoint");
                if let Err(e) = self.checkpoint() {
                    tracing::error!("checkpoint failed: {}", e.message);
                }
            }
            Command::Shutdown(signal) => {
                tracing::info!("{signal}: checkpointing and exiting; the run stays resumable");
                return Some(Outcome::Interrupted);
            }
        }
        None
    }

    fn set_paused(&mut self, paused: bool) {
        self.paused = paused;
        self.record.state = self.state();
        tracing::info!(
            "{} at step {}",
            if paused { "paused" } else { "continuing" },
            self.sim.steps()
        );
        self.publish();
        if let Err(e) = self.save_record() {
            tracing::error!("cannot write the run record: {e:#}");
        }
    }

    fn step_chunk(&mut self) {
        let start = Instant::now();
        let taken = self.sim.advance(self.chunk);
        let elapsed = start.elapsed();
        self.wall_s += elapsed.as_secs_f64();
        if taken > 0 {
            let per_step = elapsed.as_secs_f64() / taken as f64;
            self.steps_per_s = 1.0 / per_step.max(1e-12);
            self.chunk =
                ((CHUNK_TARGET.as_secs_f64() / per_step.max(1e-12)) as u64).clamp(1, 20_000);
        }
        for frame in self.sim.take_frames() {
            if let Err(e) = output::write_frame(&self.folder.dir, &frame) {
                tracing::error!("cannot write frame of step {}: {e:#}", frame.step);
            }
        }
        self.publish();
    }

    /// Publishes the status and appends new history rows; never waits for a reader beyond
    /// the instant a reader holds the history lock to copy rows.
    fn publish(&mut self) {
        let rows = self.sim.history();
        {
            let mut shared = self.history.write().unwrap_or_else(|p| p.into_inner());
            if shared.len() < rows.len() {
                let from = shared.len();
                shared.extend_from_slice(&rows[from..]);
            }
        }
        let status = self.status();
        self.record.status = Some(status.clone());
        self.live.send_replace(Live {
            status,
            last_checkpoint: self.last_checkpoint,
        });
    }

    fn status(&self) -> RunStatus {
        RunStatus {
            last_checkpoint_error: self.last_checkpoint_error.clone(),
            ..status_of(
                &self.sim,
                &self.record,
                self.wall_s,
                self.steps_per_s,
                self.last_checkpoint,
            )
        }
    }

    fn save_record(&self) -> Result<()> {
        let mut record = self.record.clone();
        record.status = Some(self.status());
        self.folder.write_record(&record)
    }

    /// Writes a checkpoint, the history so far and the record; on failure, says which of
    /// them failed, keeps the reason for the status and publishes it.
    fn checkpoint(&mut self) -> Result<String, CheckpointFailure> {
        let result = self.try_checkpoint();
        self.last_checkpoint_error = result.as_ref().err().map(|e| e.message.clone());
        self.publish();
        if result.is_err() {
            if let Err(e) = self.save_record() {
                tracing::error!("cannot write the run record: {e:#}");
            }
        }
        result
    }

    fn try_checkpoint(&mut self) -> Result<String, CheckpointFailure> {
        let start = Instant::now();
        let step = self.sim.steps();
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
        let bytes = checkpoint::encode(&self.sim, &self.record.config_hash, self.wall_s)
            .map_err(failed(false))?;
        let written = checkpoint::write(&self.folder.dir, &bytes).map_err(failed(false))?;
        self.last_checkpoint = Some(SystemTime::now());
        self.next_checkpoint = Instant::now() + self.checkpoint_every;
        self.record.checkpointed_step = Some(step);
        output::write_history(&self.folder.dir, self.sim.history())
            .context("history.csv was not updated")
            .map_err(failed(true))?;
        self.publish();
        self.save_record()
            .context("the run record was not updated")
            .map_err(failed(true))?;
        let message = format!(
            "checkpoint {} at step {step} ({:.1} MB in {:.0} ms)",
            file_name(&written.path),
            bytes.len() as f64 / 1e6,
            start.elapsed().as_secs_f64() * 1e3
        );
        tracing::info!("{message}");
        if !written.rotation_problems.is_empty() {
            return Err(failed(true)(anyhow::anyhow!(
                "rotation left older files: {}",
                written.rotation_problems.join("; ")
            )));
        }
        Ok(message)
    }

    fn finish(&mut self, outcome: Outcome) -> Result<()> {
        let saved = self.checkpoint();
        match outcome {
            Outcome::Finished => {
                let summary = simulate::write_results(
                    &self.sim,
                    &self.folder.dir,
                    &self.config,
                    self.wall_s,
                )?;
                tracing::info!(
                    "finished ({}): ITS {:.1} kPa, peak {:.2} N, {} steps",
                    summary.stop_reason.as_str(),
                    summary.its_kpa,
                    summary.peak_load_n,
                    summary.steps
                );
                self.record.state = RunState::Finished;
            }
            Outcome::Stopped => self.record.state = RunState::Stopped,
            Outcome::Interrupted => {}
        }
        self.publish();
        self.save_record()?;
        if let Some(to) = self.stop_reply.take() {
            let _ = to.send(match &saved {
                Ok(message) => Ok(format!("stopped; {message}")),
                Err(e) if e.written => Err(format!("stopped; {}", e.message)),
                Err(e) => Err(format!("stopped, but {}", e.message)),
            });
        }
        saved.map(|_| ()).map_err(|e| anyhow::anyhow!(e.message))
    }
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

fn status_of(
    sim: &Simulation,
    record: &RunRecord,
    wall_s: f64,
    steps_per_s: f64,
    last_checkpoint: Option<SystemTime>,
) -> RunStatus {
    RunStatus {
        name: record.name.clone(),
        mixture: record.mixture.clone(),
        seed: record.seed,
        state: record.state,
        telemetry: sim.telemetry(),
        wall_s,
        steps_per_s,
        last_checkpoint_age_s: age_s(last_checkpoint),
        last_checkpoint_error: None,
        config_hash: record.config_hash.clone(),
    }
}
