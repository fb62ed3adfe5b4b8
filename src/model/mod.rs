//! The physics of the ITS test, pure: no I/O, no threads of its own, no terminal.
//!
//! [`Simulation`] is the run state. Build it from [`params::ModelParams`] and a seed, step it
//! with [`Simulation::advance`], read it through [`view`], and serialise it whole to snapshot
//! and restore a run.

pub mod bodies;
pub mod contact;
pub mod contacts;
pub mod links;
pub mod loading;
pub mod material;
pub mod measure;
pub mod neighbours;
pub mod params;
pub mod post_peak;
pub mod simulation;
pub mod specimen;
mod team;
pub mod view;

pub use simulation::{BuildError, Simulation};
