//! Surveys and grid bearings.
//!
//! One test binary per theme, so that the library is linked a few times, not once
//! per file.

#[path = "../common/mod.rs"]
mod common;

mod gama;
mod geodesy;
mod survey;
