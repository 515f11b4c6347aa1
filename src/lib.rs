//! `gyrocompass`: host software for 9A184-class ring-laser-gyro north finders.
//!
//! A 9A184-class unit is a Zeeman ring-laser gyro on a 16-position rotary platform
//! with two accelerometers, on RS-485. This crate speaks its code-packet protocol,
//! runs the measurement method and computes the true azimuth of the reference
//! axis, pitch and roll, each with its error budget. The `gyrocompass` binary is
//! its command line (feature `cli`); a program can use the library alone
//! (`default-features = false` compiles no command-line crate).
//!
//! # The layers, from the top
//!
//! - [`job`] and [`site`]: what a measurement is to be (a site, a scheme and its
//!   timing, a profile, until a dwell, a target or a time), checked once.
//! - [`sequencer`]: the method on a unit: identify, preliminary dwells, the turn to
//!   east–west, "+" and "−" (…), solve and self-check, return.
//! - [`solve`]: pure numbers: the fit, the azimuth, the error budget, the
//!   self-check statistics. No I/O.
//! - [`device`], [`link`], [`transport`]: the unit's typed API, one request and one
//!   reply with retries, and the bytes on a serial port, TCP, the simulated unit
//!   (feature `sim`) or a capture replayed. The frames are the
//!   `gyrocompass-protocol` crate's (sans-IO).
//! - [`capture`], [`survey`], [`characterise`], [`geodesy`], [`gnss`]: captures and
//!   their replay, scripted surveys and their journal, long static records, grid
//!   bearings, GNSS fixes.
//!
//! `docs/architecture.md` says what each module owns and must not touch; every
//! error has a [`error::Class`], which the command line maps to its exit code.
//!
//! # A measurement on a unit
//!
//! ```
//! use gyrocompass::job::{Job, JobSpec};
//! use gyrocompass::profile::Profile;
//! use gyrocompass::scheme::Scheme;
//! use gyrocompass::sequencer::{measure_on, NoProgress};
//! use gyrocompass::site::{Latitude, Site};
//! use gyrocompass::transport::{OpenOptions, PortAddress};
//!
//! // `/dev/ttyUSB0` or `tcp:host:4001` for a real unit; here the simulated one.
//! let port: PortAddress = "sim:azimuth=123.4,seed=7".parse()?;
//! let opts = OpenOptions { baud: 115_200, device_speed: 1.0, rs485: false };
//! let site = Site::at(Latitude::from_deg(55.7)?);
//! let job = Job::new(JobSpec::new(site, Scheme::Classic, Profile::named("dup4").unwrap()))?;
//! let m = measure_on(port.at_latitude(Some(site.lat)).open(&opts)?, 1, "sim", job, &mut NoProgress)?;
//! let p90 = m.azimuth.p90_deg.unwrap();
//! assert!((m.azimuth.deg - 123.4).abs() < 3.0 * p90);
//! println!("azimuth {:.3}° ± {:.3}° (p = 0.9)", m.azimuth.deg, p90);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Recording a measurement and replaying it
//!
//! A capture holds every byte on the line; replaying it runs the host's code again
//! against those bytes, strictly, and gives the same result.
//!
//! ```
//! # use gyrocompass::job::{Job, JobSpec};
//! # use gyrocompass::profile::Profile;
//! # use gyrocompass::scheme::Scheme;
//! # use gyrocompass::sequencer::{measure_on, NoProgress};
//! # use gyrocompass::site::{Latitude, Site};
//! # use gyrocompass::transport::{record::Recorder, OpenOptions, PortAddress};
//! let path = std::env::temp_dir().join(format!("doc-{}.capture", std::process::id()));
//! let opts = OpenOptions { baud: 115_200, device_speed: 1.0, rs485: false };
//! let site = Site::at(Latitude::from_deg(35.0)?);
//! let job = Job::new(JobSpec::new(site, Scheme::Symmetric, Profile::named("dup4").unwrap()))?;
//!
//! let unit = "sim:lat=35,seed=3".parse::<PortAddress>()?.open(&opts)?;
//! let prov = gyrocompass::capture::provenance("measure", &[], Some(35.0));
//! let recorder = Recorder::create(unit, &path, true, &prov)?;
//! let first = measure_on(Box::new(recorder), 1, "sim", job.clone(), &mut NoProgress)?;
//!
//! let replayed = format!("replay:{}", path.display()).parse::<PortAddress>()?.open(&opts)?;
//! let again = measure_on(replayed, 1, "replay", job, &mut NoProgress)?;
//! assert_eq!(first.azimuth.deg, again.azimuth.deg);
//! # std::fs::remove_file(&path)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Solving recorded dwells
//!
//! [`solve::solve`] takes the dwells (the gyro's cumulative angle, the
//! accelerometers, the platform angle) and the site, and gives the attitude with
//! its budget. Here the dwells are synthesised, noise-free:
//!
//! ```
//! use gyrocompass::attitude::Attitude;
//! use gyrocompass::scheme::{plan, Scheme};
//! use gyrocompass::site::Latitude;
//! use gyrocompass::solve::{solve, synthesize, SolveInput, SolveOptions, SynthOptions};
//!
//! let lat = Latitude::from_deg(55.7)?;
//! let truth = Attitude { heading_rad: 0.3, pitch_rad: 0.01, roll_rad: -0.02 };
//! let (preliminary, dwells) =
//!     synthesize(&truth, lat.rad(), &plan(Scheme::Classic, 4, 230.0), &SynthOptions::default());
//! let input = SolveInput {
//!     preliminary,
//!     dwells,
//!     lat,
//!     pulse_rad: 0.0,
//!     profile: gyrocompass::profile::Profile::named("dup4").unwrap(),
//!     options: SolveOptions::default(),
//! };
//! let s = solve(&input)?;
//! assert!((s.heading_rad - 0.3).abs() < 1e-6);
//! assert!(s.heading_sigma_rad > 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Reading a survey's journal
//!
//! [`survey::read_journal`] reads a journal line by line, judging each, and
//! [`survey::stats`] gives each station's statistics:
//!
//! ```no_run
//! let journal = gyrocompass::survey::read_journal("survey.jsonl".as_ref(), false)?;
//! for st in gyrocompass::survey::stats(&journal.entries) {
//!     println!("{}: {:.4}° ± {:.4}° (s.e., n = {})", st.station, st.mean_azimuth_deg, st.se_deg, st.n);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

pub mod allan;
pub mod attitude;
pub mod capture;
pub mod characterise;
pub mod conformance;
pub mod device;
pub mod durable;
pub mod earth;
pub mod error;
pub mod field;
pub mod files;
pub mod geodesy;
pub mod gnss;
pub mod interrupt;
pub mod job;
pub mod link;
#[cfg(feature = "sim")]
pub mod montecarlo;
pub mod nmea_out;
#[cfg(feature = "plot")]
pub mod plot;
pub mod ports;
pub mod profile;
pub mod quality;
pub mod report;
pub mod scheme;
pub mod sequencer;
#[cfg(feature = "sim")]
pub mod sim;
pub mod site;
pub mod solve;
pub mod survey;
pub mod transport;
pub mod units;
