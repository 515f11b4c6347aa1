//! `gyrocompass`: host software for 9A184-class ring-laser-gyro north finders.
//!
//! See `docs/architecture.md` for the layers and what each module owns.

pub mod allan;
pub mod attitude;
pub mod capture;
pub mod characterise;
pub mod conformance;
pub mod device;
pub mod durable;
pub mod earth;
pub mod error;
pub mod files;
pub mod geodesy;
pub mod gnss;
pub mod interrupt;
pub mod link;
#[cfg(feature = "sim")]
pub mod montecarlo;
pub mod plot;
pub mod ports;
pub mod profile;
pub mod quality;
pub mod report;
pub mod scheme;
pub mod sequencer;
#[cfg(feature = "sim")]
pub mod sim;
pub mod solve;
pub mod survey;
pub mod transport;
pub mod units;
