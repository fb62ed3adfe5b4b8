//! itsdem: a 2D discrete element model of the indirect tensile strength (Brazilian) test of
//! asphalt mixtures, with the layers that run it for real: configs, outputs, a daemon with
//! checkpoints, a terminal UI and reports.

pub mod bench;
pub mod config;
pub mod daemon;
pub mod model;
pub mod output;
pub mod protocol;
pub mod report;
pub mod simulate;
pub mod tui;
