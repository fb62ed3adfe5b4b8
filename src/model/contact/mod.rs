//! Contact laws, one file each. Each law is a pure function of the relative displacement of
//! two discs and of its own history; forces are in newtons, displacements in metres.

pub mod burgers;
pub mod cohesive;
pub mod hertz;
