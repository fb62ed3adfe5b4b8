//! `itsdem attach`: the terminal UI.
