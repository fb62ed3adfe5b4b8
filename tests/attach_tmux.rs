//! `itsdem attach` end to end: a real daemon on the smoke specimen, watched from a real terminal
//! (a tmux pane of 100 x 30, driven with send-keys and read with capture-pane): attach, watch the
//! load rise, pause, continue, detach, attach again, stop from the screen, resume. Skipped, with
//! a message, where tmux is not installed.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_itsdem");
/// Bound on every wait, so that a stuck screen fails the test instead of hanging it.
const PATIENCE: Duration = Duration::from_secs(180);

/// The smoke config loaded 5 times slower, so that the test can watch the load rise and pause
/// the run before the specimen fails.
fn slow_config(root: &Path) -> PathBuf {
    common::slow_smoke_config(root, 5.0)
}

fn itsdem(root: &Path, args: &[&str]) -> Output {
    common::itsdem_in(root, args)
}

fn status(root: &Path, name: &str) -> serde_json::Value {
    let out = itsdem(root, &["status", name, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// A tmux server of our own (its own socket name), killed when dropped, together with the run.
struct Tmux {
    server: String,
    root: PathBuf,
    run: String,
}

impl Tmux {
    fn command(&self, args: &[&str]) -> Output {
        Command::new("tmux")
            .arg("-L")
            .arg(&self.server)
            .args(args)
            .output()
            .expect("tmux runs")
    }

    /// Opens a 100 x 30 session running `itsdem attach`, then printing its exit code.
    fn attach(&self, session: &str) {
        let line = format!(
            "env LANG=C.UTF-8 LC_ALL= '{BIN}' attach {} --dir '{}'; echo ATTACH-EXIT=$?; sleep 600",
            self.run,
            self.root.display()
        );
        let out = self.command(&[
            "new-session",
            "-d",
            "-s",
            session,
            "-x",
            "100",
            "-y",
            "30",
            &line,
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }

    fn keys(&self, session: &str, keys: &str) {
        let out = self.command(&["send-keys", "-t", session, keys]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }

    fn screen(&self, session: &str) -> Vec<String> {
        let out = self.command(&["capture-pane", "-p", "-t", session]);
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(str::to_string)
            .collect()
    }

    /// Waits until the screen satisfies `done`, and returns it.
    fn wait_for(&self, what: &str, session: &str, done: impl Fn(&[String]) -> bool) -> Vec<String> {
        let start = Instant::now();
        loop {
            let screen = self.screen(session);
            if done(&screen) {
                return screen;
            }
            assert!(
                start.elapsed() < PATIENCE,
                "gave up waiting for {what}; the screen:\n{}",
                screen.join("\n")
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.command(&["kill-server"]);
        let _ = itsdem(&self.root, &["stop", &self.run]);
    }
}

/// The number after `label` on the header lines ("step 123", "peak 4.5 N").
fn figure(screen: &[String], label: &str) -> Option<f64> {
    screen.iter().take(3).find_map(|line| {
        let at = line.find(&format!(" {label} "))? + label.len() + 2;
        line[at..].split_whitespace().next()?.parse().ok()
    })
}

fn title(screen: &[String]) -> &str {
    screen.first().map_or("", |s| s.as_str())
}

#[test]
fn attach_watch_pause_detach_and_attach_again() {
    if Command::new("tmux").arg("-V").output().is_err() {
        eprintln!("SKIPPED attach_watch_pause_detach_and_attach_again: tmux is not installed");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("runs");
    let config = slow_config(dir.path());
    let run = "e2e";
    let out = itsdem(
        &root,
        &[
            "run",
            config.to_str().unwrap(),
            "--name",
            run,
            "--threads",
            "1",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tmux = Tmux {
        server: format!("itsdem-test-{}", std::process::id()),
        root: root.clone(),
        run: run.to_string(),
    };

    // Attach (the only live run, so no name is needed... but name it, as users do) and watch
    // the peak load rise.
    tmux.attach("first");
    let screen = tmux.wait_for("a load above zero", "first", |s| {
        figure(s, "peak").is_some_and(|p| p > 0.5)
    });
    assert!(title(&screen).contains(run) && title(&screen).contains("RUNNING"));
    let first_peak = figure(&screen, "peak").unwrap();
    tmux.wait_for("the load to rise", "first", |s| {
        figure(s, "peak").is_some_and(|p| p > first_peak * 1.5)
    });

    // Pause: the step stops, on the screen and for `itsdem status`.
    tmux.keys("first", "p");
    let screen = tmux.wait_for("PAUSED", "first", |s| title(s).contains("PAUSED"));
    let paused_step = figure(&screen, "step").unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let later = tmux.screen("first");
    assert_eq!(
        figure(&later, "step"),
        Some(paused_step),
        "{}",
        later.join("\n")
    );
    assert_eq!(status(&root, run)["step"].as_f64(), Some(paused_step));
    assert!(later.last().unwrap().contains("p continue"));

    // Continue, and the step moves again.
    tmux.keys("first", "p");
    tmux.wait_for("the step to move on", "first", |s| {
        title(s).contains("RUNNING") && figure(s, "step").is_some_and(|n| n > paused_step)
    });

    // Detach: the client ends cleanly and says so; the daemon runs on.
    tmux.keys("first", "d");
    let screen = tmux.wait_for("the client to exit", "first", |s| {
        s.iter().any(|l| l.contains("ATTACH-EXIT="))
    });
    let all = screen.join("\n");
    assert!(all.contains("ATTACH-EXIT=0"), "{all}");
    assert!(all.contains("detached from e2e"), "{all}");
    let after = status(&root, run);
    assert_eq!(after["state"], "running", "{after}");
    let detached_step = after["step"].as_f64().unwrap();

    // Attach again: the run has gone on meanwhile.
    tmux.attach("second");
    let screen = tmux.wait_for("the second attach", "second", |s| {
        title(s).contains("RUNNING") && figure(s, "step").is_some_and(|n| n > detached_step)
    });
    assert!(figure(&screen, "peak").unwrap() >= first_peak);

    // Stop from the screen: it asks first, then the run ends as stopped and the screen says
    // so and keeps its picture.
    tmux.keys("second", "x");
    tmux.wait_for("the confirmation", "second", |s| {
        s.iter().any(|l| l.contains("Stop the run?"))
    });
    tmux.keys("second", "y");
    let screen = tmux.wait_for("the stopped run", "second", |s| {
        s.iter()
            .any(|l| l.contains("DISCONNECTED: the run is stopped"))
    });
    assert!(title(&screen).contains("STOPPED"), "{}", screen.join("\n"));
    assert!(screen.iter().any(|l| l.contains("crack map")));
    assert_eq!(status(&root, run)["state"], "stopped");

    // Resume it: the screen reconnects by itself.
    let out = itsdem(&root, &["resume", run]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    tmux.wait_for("the reconnection", "second", |s| {
        title(s).contains("RUNNING") && !s.iter().any(|l| l.contains("DISCONNECTED"))
    });
    tmux.keys("second", "q");
    tmux.wait_for("the client to exit", "second", |s| {
        s.iter().any(|l| l.contains("ATTACH-EXIT=0"))
    });
}
