//! `gyrocompass`: host software for 9A184-class ring-laser-gyro north finders.
//!
//! See `docs/architecture.md` for the layers and what each module owns.

pub mod attitude;
pub mod earth;
pub mod profile;
pub mod scheme;
pub mod solve;
pub mod units;
pub mod sim;
pub mod transport;
pub mod device;
pub mod link;
pub mod quality;
pub mod report;
pub mod sequencer;
pub mod cli_support;
