//! The measurement through the host's real code: results and error bars, the simulated unit's firmware and physics, replayed captures, characterisation.
//!
//! One test binary per theme, so that the library is linked a few times, not once
//! per file.

#[path = "../common/mod.rs"]
mod common;

mod characterise;
mod magnetic;
mod measure;
mod replay_golden;
mod sim_firmware;
mod sim_physics;
