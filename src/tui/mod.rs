//! `itsdem attach`: the terminal UI of a run. [`app`] holds the state, [`render`] draws it,
//! [`crackmap`] rasterises the specimen, [`client`] talks to the daemon, [`picker`] chooses
//! among several live runs and [`open`] finds the run and reads its folder; this module owns
//! the terminal and the event loop.

pub mod app;
pub mod client;
pub mod crackmap;
pub mod open;
pub mod picker;
pub mod render;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use crossterm::event::{Event, KeyEvent, KeyEventKind};
use ratatui::DefaultTerminal;
use tokio::sync::mpsc;

use crate::tui::app::{App, Look, Request};
use crate::tui::client::{run_connection, ClientOptions};
use crate::tui::crackmap::Glyphs;

pub use open::attach;

/// `itsdem attach [NAME] [--dir DIR] [--ascii]`.
#[derive(Debug, Clone, clap::Args)]
pub struct AttachArgs {
    /// The run; without it, the only live run, or a list to pick from.
    #[arg(value_parser = crate::cli::run_name)]
    pub name: Option<String>,
    /// Folder holding the runs (default: $ITSDEM_HOME, else ./checkpoints).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Draw with plain ASCII only (also chosen when the locale is not UTF-8).
    #[arg(long)]
    pub ascii: bool,
}

/// Whether the locale asks for UTF-8, from `LC_ALL`, `LC_CTYPE` and `LANG` in that order of
/// precedence (the first one set and not empty decides).
pub fn locale_is_utf8(lc_all: Option<&str>, lc_ctype: Option<&str>, lang: Option<&str>) -> bool {
    let locale = [lc_all, lc_ctype, lang]
        .into_iter()
        .flatten()
        .find(|v| !v.is_empty());
    locale.is_some_and(|v| {
        let v = v.to_ascii_lowercase();
        v.contains("utf-8") || v.contains("utf8")
    })
}

/// How to draw, from the flag and the environment (locale, NO_COLOR).
pub fn look_from_env(ascii: bool) -> Look {
    let var = |name: &str| std::env::var(name).ok();
    let utf8 = locale_is_utf8(
        var("LC_ALL").as_deref(),
        var("LC_CTYPE").as_deref(),
        var("LANG").as_deref(),
    );
    Look {
        glyphs: if ascii || !utf8 {
            Glyphs::Ascii
        } else {
            Glyphs::Unicode
        },
        color: var("NO_COLOR").is_none_or(|v| v.is_empty()),
    }
}

/// The terminal in raw mode on the alternate screen, restored when dropped (ratatui also
/// restores it from its panic hook).
pub struct TerminalSession {
    pub terminal: DefaultTerminal,
}

impl TerminalSession {
    pub fn start() -> Result<Self> {
        let terminal = ratatui::try_init().context("cannot set up the terminal")?;
        Ok(TerminalSession { terminal })
    }
}

impl Drop for TerminalSession {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

/// What the keyboard thread passes on.
enum Input {
    Key(KeyEvent),
    Resize,
    /// The terminal cannot be read any more.
    Closed,
}

/// Reads terminal events on a thread of its own until `stop` is set.
fn spawn_input(stop: Arc<AtomicBool>, sender: mpsc::UnboundedSender<Input>) {
    std::thread::spawn(move || {
        while !stop.load(Ordering::Relaxed) {
            let input = match crossterm::event::poll(Duration::from_millis(100)) {
                Ok(false) => continue,
                Ok(true) => match crossterm::event::read() {
                    Ok(Event::Key(key)) if key.kind != KeyEventKind::Release => Input::Key(key),
                    Ok(Event::Resize(..)) => Input::Resize,
                    Ok(_) => continue,
                    Err(_) => Input::Closed,
                },
                Err(_) => Input::Closed,
            };
            let closed = matches!(input, Input::Closed);
            if sender.send(input).is_err() || closed {
                return;
            }
        }
    });
}

/// Runs the attach screen until the user detaches, the terminal goes or a signal arrives.
/// With `socket` the screen connects to the daemon (asking `socket` for the path before each
/// attempt); without, it only shows what `app` holds.
pub fn run_screen<F>(session: &mut TerminalSession, mut app: App, socket: Option<F>) -> Result<()>
where
    F: Fn() -> PathBuf + Send + 'static,
{
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the event loop")?;
    let stop = Arc::new(AtomicBool::new(false));
    let (input_sender, mut inputs) = mpsc::unbounded_channel();
    spawn_input(stop.clone(), input_sender);
    let result = runtime.block_on(async {
        use tokio::signal::unix::{signal, SignalKind};
        let (request_sender, requests) = mpsc::unbounded_channel();
        let (event_sender, mut events) = mpsc::unbounded_channel();
        if let Some(socket) = socket {
            tokio::spawn(run_connection(
                socket,
                ClientOptions::default(),
                requests,
                event_sender,
            ));
        }
        let mut terminate = signal(SignalKind::terminate())?;
        let mut hangup = signal(SignalKind::hangup())?;
        let mut interrupt = signal(SignalKind::interrupt())?;
        let mut tick = tokio::time::interval(Duration::from_secs(1));
        loop {
            app.expire(std::time::Instant::now());
            session
                .terminal
                .draw(|frame| render::render(frame, &app))
                .context("cannot draw on the terminal")?;
            tokio::select! {
                Some(event) = events.recv() => app.on_event(event),
                input = inputs.recv() => match input {
                    Some(Input::Key(key)) => {
                        if !handle_key(&mut app, key, &request_sender) {
                            break;
                        }
                    }
                    Some(Input::Resize) => session.terminal.autoresize()?,
                    Some(Input::Closed) | None => break,
                },
                _ = terminate.recv() => break,
                _ = hangup.recv() => break,
                _ = interrupt.recv() => break,
                _ = tick.tick() => {}
            }
        }
        anyhow::Ok(())
    });
    // The keyboard thread stops at its next poll. It is not joined: when the terminal has
    // gone (a dropped SSH session), crossterm's poll never returns, and waiting for it would
    // keep a headless client alive and spinning.
    stop.store(true, Ordering::Relaxed);
    result
}

/// Passes a key to the app and its request to the connection; false when the user detaches.
fn handle_key(
    app: &mut App,
    key: KeyEvent,
    requests: &mpsc::UnboundedSender<crate::protocol::ClientMessage>,
) -> bool {
    match app.on_key(key) {
        Some(Request::Send(message)) => {
            if requests.send(message).is_err() {
                app.say("not connected");
            }
            true
        }
        Some(Request::Detach) => false,
        None => true,
    }
}
