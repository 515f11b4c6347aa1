//! The command line from outside: flags, files, signals, terminals, pipes, ports, the HTML record, the documented figures.
//!
//! One test binary per theme, so that the library is linked a few times, not once
//! per file.

#[path = "../common/mod.rs"]
mod common;

mod cli;
mod completions;
mod config;
mod docs;
mod e2e_ports;
mod hardware;
mod hostile;
mod house;
mod nmea;
mod no_lost_results;
mod report;
mod terminal;
