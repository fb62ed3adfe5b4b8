//! Long runs as daemons: checkpoints, resume, control over a Unix socket.
