//! One file per subcommand, each with its `Args` and `run`.

pub mod budget;
pub mod characterise;
pub mod completions;
pub mod conformance;
pub mod decode;
pub mod info;
pub mod measure;
#[cfg(feature = "sim")]
pub mod montecarlo;
pub mod plan;
pub mod ports;
pub mod replay;
pub mod report;
pub mod reset;
pub mod rotate;
pub mod self_test;
#[cfg(feature = "sim")]
pub mod sim;
pub mod status;
pub mod survey;
