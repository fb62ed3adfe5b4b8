//! The life of one daemon process: lock the run, log to its folder, restore or build the
//! simulation, serve the control socket while the runner steps, clean up at the end.

use std::sync::Arc;
use std::time::SystemTime;

use anyhow::{bail, Context, Result};
use tokio::signal::unix::{signal, Signal, SignalKind};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tracing_subscriber::fmt::writer::MakeWriterExt;

use crate::config::Config;
use crate::daemon::checkpoint::{self, CheckpointError};
use crate::daemon::runfolder::{RunFolder, RunRecord};
use crate::daemon::runner::{Command, Outcome, Runner, RunnerSetup};
use crate::daemon::server::{self, Shared};
use crate::protocol::RunState;
use crate::simulate;

/// How long the clients get for their last answers when the run ends.
const CLIENT_GRACE: std::time::Duration = std::time::Duration::from_secs(3);

/// Runs the daemon of `folder` in this process until the run finishes, is stopped or the
/// process is told to exit. Everything is logged to the run's daemon.log (and stderr).
pub fn run_daemon(folder: RunFolder) -> Result<()> {
    init_logging(&folder)?;
    let result = drive(&folder);
    match &result {
        Ok(outcome) => tracing::info!("daemon exits: {outcome:?}"),
        Err(e) => tracing::error!("daemon fails: {e:#}"),
    }
    result.map(|_| ())
}

fn init_logging(folder: &RunFolder) -> Result<()> {
    let path = folder.log_path();
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .with_context(|| format!("cannot open the log {}", path.display()))?;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // A second initialisation (tests calling in one process) keeps the first subscriber.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(false)
        .with_target(false)
        .with_writer(Arc::new(file).and(std::io::stderr))
        .try_init();
    std::panic::set_hook(Box::new(|info| tracing::error!("panic: {info}")));
    Ok(())
}

fn drive(folder: &RunFolder) -> Result<Outcome> {
    let _lock = folder.lock()?;
    let mut record = folder.read_record()?;
    record.pid = Some(std::process::id());
    if record.state == RunState::Stopped {
        record.state = RunState::Running;
    }
    folder.write_record(&record)?;
    tracing::info!(
        "daemon pid {} for run {:?} in {}",
        std::process::id(),
        record.name,
        folder.dir.display()
    );
    crate::init_worker_threads(record.threads)?;
    let config = Config::load(&folder.config_path())?;
    if config.hash() != record.config_hash {
        bail!(
            "{} was changed since the run started (hash {}, the run's is {}); put the original back",
            folder.config_path().display(),
            config.hash(),
            record.config_hash
        );
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let _context = runtime.enter();
    let signals = [
        (signal(SignalKind::terminate())?, "SIGTERM"),
        (signal(SignalKind::interrupt())?, "SIGINT"),
        (signal(SignalKind::hangup())?, "SIGHUP"),
    ];
    let setup = restore(folder, config, record)?;
    let socket = folder.socket_path();
    let listener = server::bind(&socket)?;
    let (commands, received) = std::sync::mpsc::channel();
    let (runner, live, history) = Runner::new(setup, received);
    let outcome = runtime.block_on(async {
        let listener = tokio::net::UnixListener::from_std(listener)?;
        let ending = CancellationToken::new();
        let shared = Arc::new(Shared {
            run: folder.name.clone(),
            commands: commands.clone(),
            live,
            history,
            ending: ending.clone(),
        });
        tracing::info!("listening on {}", socket.display());
        let clients = TaskTracker::new();
        let server = tokio::spawn(server::serve(listener, shared, clients.clone()));
        let forwarder = tokio::spawn(forward_signals(signals, commands));
        let outcome = tokio::task::spawn_blocking(move || runner.run()).await;
        server.abort();
        forwarder.abort();
        ending.cancel();
        clients.close();
        if tokio::time::timeout(CLIENT_GRACE, clients.wait())
            .await
            .is_err()
        {
            tracing::warn!("some clients did not take their last answer in {CLIENT_GRACE:?}");
        }
        outcome.context("the stepping thread failed")?
    });
    if let Err(e) = std::fs::remove_file(&socket) {
        tracing::warn!("cannot remove {}: {e}", socket.display());
    }
    outcome
}

/// Turns SIGTERM and SIGINT into an exit with a checkpoint, SIGHUP into a checkpoint.
async fn forward_signals(
    signals: [(Signal, &'static str); 3],
    commands: std::sync::mpsc::Sender<Command>,
) {
    let [(mut term, _), (mut int, _), (mut hup, _)] = signals;
    loop {
        let command = tokio::select! {
            _ = term.recv() => Command::Shutdown("SIGTERM"),
            _ = int.recv() => Command::Shutdown("SIGINT"),
            _ = hup.recv() => Command::Checkpoint,
        };
        if commands.send(command).is_err() {
            return;
        }
    }
}

/// The runner's start: the newest checkpoint that verifies (corrupt newer ones are reported
/// and set aside), else the simulation built afresh from the config and seed.
fn restore(folder: &RunFolder, config: Config, record: RunRecord) -> Result<RunnerSetup> {
    let loaded = checkpoint::load_newest(&folder.dir, &record.config_hash)?;
    for rejected in &loaded.rejected {
        tracing::warn!("{rejected}; falling back to the previous checkpoint");
        if let CheckpointError::Corrupt { path, .. } = rejected {
            match checkpoint::set_aside(path) {
                Ok(aside) => tracing::warn!("kept the rejected file as {}", aside.display()),
                Err(e) => tracing::warn!("cannot set {} aside: {e}", path.display()),
            }
        }
    }
    let checkpoint_every = std::time::Duration::from_secs(record.checkpoint_every_s);
    let setup = match loaded.checkpoint {
        Some((path, checkpoint)) => {
            tracing::info!(
                "resuming from {} at step {}",
                path.display(),
                checkpoint.header.step
            );
            let written: Option<SystemTime> =
                std::fs::metadata(&path).and_then(|m| m.modified()).ok();
            RunnerSetup {
                sim: checkpoint.simulation,
                folder: folder.clone(),
                config,
                record,
                wall_s: checkpoint.header.wall_s,
                last_checkpoint: written,
                checkpoint_every,
            }
        }
        None => {
            if !loaded.rejected.is_empty() {
                tracing::warn!("no checkpoint verifies: starting the run again from step 0");
            }
            let mut sim = simulate::build(&config, record.seed)?;
            sim.set_max_steps(record.max_steps);
            tracing::info!(
                "built the specimen: {} discs, {} bonds, dt {:.3e} s",
                sim.disc_count(),
                sim.links().len(),
                sim.dt
            );
            RunnerSetup {
                sim,
                folder: folder.clone(),
                config,
                record,
                wall_s: 0.0,
                last_checkpoint: None,
                checkpoint_every,
            }
        }
    };
    Ok(setup)
}
