//! A measurement job: where, with which scheme and timing, with what a priori
//! figures, and until when.
//!
//! "This site, this scheme, this profile, until this target or this time limit" is
//! one value: a [`JobSpec`] says it, and [`Job::new`] checks it once and plans it
//! (the "+" dwell a target or a time limit asks for, the stop rule, the a priori
//! bound and the device time expected). `measure`, `plan`, `survey`, `montecarlo`
//! and a script all build a job this way; the sequencer takes only a [`Job`], so
//! nothing it runs has been left unchecked.
//!
//! ```
//! use gyrocompass::job::{Job, JobSpec, Until};
//! use gyrocompass::profile::Profile;
//! use gyrocompass::scheme::Scheme;
//! use gyrocompass::site::{Latitude, Site};
//!
//! let site = Site::at(Latitude::from_deg(55.7)?);
//! let spec = JobSpec {
//!     until: Until::Target { target_deg: 10.0 / 60.0, confidence: Default::default(), max_time_s: None },
//!     ..JobSpec::new(site, Scheme::Classic, Profile::named("dup4").unwrap())
//! };
//! let job = Job::new(spec)?;
//! assert!(job.dwell_s() > 60.0 && job.dwell_s() < 230.0);
//! assert!(job.a_priori().unwrap().p90_deg <= 10.0 / 60.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use serde::Serialize;

use crate::error::Class;
use crate::field::{Field, FieldError, FieldKind, SiteField};
use crate::profile::Profile;
use crate::scheme::{Scheme, Timing};
use crate::sequencer::StopRule;
use crate::site::Site;
use crate::solve::target::{self, Confidence, NOMINAL_PULSE_ARCSEC};
use crate::solve::{Budget, SolveError, SolveOptions, MIN_DWELL_S};

/// When the measurement ends.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "until", rename_all = "snake_case")]
pub enum Until {
    /// After the planned dwells: the "+" dwell of the classic scheme, s (every
    /// scheme: 2× in all).
    Dwell {
        /// The "+" dwell, s.
        dwell_s: f64,
    },
    /// When the measurement's own bound reaches a target (the classic scheme; the
    /// others run the plan chosen for it), or at a time limit.
    Target {
        /// The target, degrees, at `confidence`.
        target_deg: f64,
        /// Which figure the target bounds.
        confidence: Confidence,
        /// The longest device time, s [default: twice the plan's].
        max_time_s: Option<f64>,
    },
    /// The longest dwells whose measurement fits this device time, s.
    MaxTime {
        /// The device time, s.
        max_time_s: f64,
    },
}

/// What a job is to be: every field public, checked by [`Job::new`].
#[derive(Debug, Clone)]
pub struct JobSpec {
    /// Where.
    pub site: Site,
    /// The scheme.
    pub scheme: Scheme,
    /// The preliminary dwells, the order and the check dwell.
    pub timing: Timing,
    /// The a priori instrument figures.
    pub profile: Profile,
    /// When it ends.
    pub until: Until,
    /// Solver options.
    pub solve: SolveOptions,
    /// Times a dwell disturbed by motion is repeated before giving up.
    pub retry_on_motion: u32,
    /// Turn back to position 0 at the end.
    pub return_home: bool,
    /// The gyro pulse's angle the plan assumes, rad (the unit's is read at
    /// identification and used by the solver).
    pub plan_pulse_rad: f64,
    /// The magnetic field the unit stands in (`vehicle`, the profile's; or
    /// `earth`, the model's at the site, which needs its longitude).
    pub field: Field,
}

impl JobSpec {
    /// The seed's measurement at a site: 10-s preliminaries, 2 × 230 s, the closing
    /// check dwell, return home, no retries.
    pub fn new(site: Site, scheme: Scheme, profile: Profile) -> JobSpec {
        JobSpec {
            site,
            scheme,
            timing: Timing::seed(crate::scheme::SEED_PRELIMINARY_S),
            profile,
            until: Until::Dwell { dwell_s: 230.0 },
            solve: SolveOptions::default(),
            retry_on_motion: 0,
            return_home: true,
            plan_pulse_rad: crate::units::arcsec_to_rad(NOMINAL_PULSE_ARCSEC),
            field: Field::vehicle(),
        }
    }
}

/// Why a job cannot be run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JobError {
    /// The latitude from the gyro with a scheme that cannot give it.
    #[error("the latitude from the gyro needs a multi-position scheme: two opposite positions do not give the horizontal Earth rate")]
    LatAutoScheme,
    /// A target or a time limit without a latitude to plan at.
    #[error("a target or a time limit needs the site's latitude (not the gyro's): the bound depends on it")]
    LatAutoUntil,
    /// No dwell meets the target.
    #[error("{0}")]
    Target(SolveError),
    /// No measurement fits the time limit, or the limit is not a duration.
    #[error("{0}")]
    MaxTime(SolveError),
    /// A dwell, a preliminary dwell or the preliminary positions cannot be run.
    #[error(transparent)]
    Timing(#[from] TimingError),
    /// The a priori budget cannot be computed.
    #[error("{0}")]
    Budget(SolveError),
    /// The site's magnetic field cannot be had (`--field earth` without a
    /// longitude, a date beyond the model).
    #[error("{0}")]
    Field(FieldError),
    /// The model's field with the latitude from the gyro.
    #[error(
        "the Earth's field needs the site's latitude for the World Magnetic Model, not the gyro's"
    )]
    FieldLatAuto,
}

impl JobError {
    /// Every job error is the caller's: a usage error.
    pub fn class(&self) -> Class {
        Class::Usage
    }
}

/// A checked, planned measurement: what the sequencer runs.
#[derive(Debug, Clone)]
pub struct Job {
    pub(crate) site: Site,
    pub(crate) scheme: Scheme,
    pub(crate) timing: Timing,
    pub(crate) profile: Profile,
    pub(crate) solve: SolveOptions,
    pub(crate) retry_on_motion: u32,
    pub(crate) return_home: bool,
    pub(crate) dwell_s: f64,
    pub(crate) stop: Option<StopRule>,
    until: Until,
    a_priori: Option<Budget>,
    expected_device_time_s: f64,
    field: Field,
    site_field: Option<SiteField>,
}

impl Job {
    /// Check a job and plan it: the "+" dwell (given, or the shortest meeting the
    /// target, or the longest fitting the time), the stop rule, the a priori budget
    /// (not with the latitude from the gyro) and the device time expected.
    pub fn new(spec: JobSpec) -> Result<Job, JobError> {
        let JobSpec {
            site,
            scheme,
            timing,
            profile,
            until,
            solve,
            retry_on_motion,
            return_home,
            plan_pulse_rad: q,
            field,
        } = spec;
        let mut profile = profile;
        // The scheme's own preliminary and dwell step, where the timing leaves them
        // to it (the preliminary fitted to the dwell once that is known).
        let mut timing = timing.for_scheme(scheme);
        if site.lat_auto && !matches!(scheme, Scheme::Multi(_)) {
            return Err(JobError::LatAutoScheme);
        }
        if site.lat_auto && !matches!(until, Until::Dwell { .. }) {
            return Err(JobError::LatAutoUntil);
        }
        check_timing(&timing)?;
        if site.lat_auto && field.kind == FieldKind::Earth {
            return Err(JobError::FieldLatAuto);
        }
        let site_field = if site.lat_auto {
            None
        } else {
            field.at(site.lat.deg(), site.lon.map(|l| l.deg())).map_err(JobError::Field)?
        };
        profile.mag_field_oe =
            field.budget_oe(profile.mag_field_oe, site_field.as_ref()).map_err(JobError::Field)?;
        let (dwell_s, a_priori) = match &until {
            Until::Dwell { dwell_s } => {
                check_dwell(scheme, *dwell_s)?;
                timing = timing.fitted_to(scheme, *dwell_s);
                let b = (!site.lat_auto)
                    .then(|| {
                        crate::solve::a_priori_budget_timed(
                            &profile, site.lat, scheme, *dwell_s, q, &solve, &timing,
                        )
                    })
                    .transpose()
                    .map_err(JobError::Budget)?;
                (*dwell_s, b)
            }
            Until::Target { target_deg, confidence, max_time_s } => {
                let (d, b, fitted) = target::plan_for_target(
                    &profile,
                    site.lat,
                    scheme,
                    *target_deg,
                    *confidence,
                    q,
                    &timing,
                )
                .map_err(JobError::Target)?;
                timing = fitted;
                if let Some(mt) = max_time_s {
                    target::longest_dwell_within(scheme, *mt, &timing)
                        .map_err(JobError::MaxTime)?;
                }
                check_dwell(scheme, d)?;
                (d, Some(b))
            }
            Until::MaxTime { max_time_s } => {
                let (d, b, fitted) =
                    target::dwell_for_time(&profile, site.lat, scheme, *max_time_s, &timing, q)
                        .map_err(JobError::MaxTime)?;
                timing = fitted;
                check_dwell(scheme, d)?;
                (d, Some(b))
            }
        };
        let expected_device_time_s = target::expected_device_time_s(scheme, dwell_s, &timing);
        let stop = match &until {
            Until::Target { target_deg, confidence, max_time_s } => {
                Some(StopRule::new(*target_deg, *confidence, *max_time_s, expected_device_time_s))
            }
            _ => None,
        };
        Ok(Job {
            site,
            scheme,
            timing,
            profile,
            solve,
            retry_on_motion,
            return_home,
            dwell_s,
            stop,
            until,
            a_priori,
            expected_device_time_s,
            field,
            site_field,
        })
    }

    /// The field the budget assumes.
    pub fn field(&self) -> &Field {
        &self.field
    }

    /// The model's field at the site, where its longitude is known (whatever the
    /// field kind): the declination and the magnetic azimuth come from it.
    pub fn site_field(&self) -> Option<&SiteField> {
        self.site_field.as_ref()
    }

    /// Where.
    pub fn site(&self) -> &Site {
        &self.site
    }
    /// The scheme.
    pub fn scheme(&self) -> Scheme {
        self.scheme
    }
    /// The timing.
    pub fn timing(&self) -> &Timing {
        &self.timing
    }
    /// The a priori figures.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }
    /// When it ends, as asked.
    pub fn until(&self) -> &Until {
        &self.until
    }
    /// The "+" dwell planned, s (under a stop rule, where the last dwell starts
    /// from).
    pub fn dwell_s(&self) -> f64 {
        self.dwell_s
    }
    /// The stop rule, with a target.
    pub fn stop(&self) -> Option<&StopRule> {
        self.stop.as_ref()
    }
    /// The a priori budget of the plan (none with the latitude from the gyro).
    pub fn a_priori(&self) -> Option<&Budget> {
        self.a_priori.as_ref()
    }
    /// The device time the plan expects, s, from the first dwell's start to the
    /// last one's end.
    pub fn expected_device_time_s(&self) -> f64 {
        self.expected_device_time_s
    }
    /// Times a dwell disturbed by motion is repeated.
    pub fn retry_on_motion(&self) -> u32 {
        self.retry_on_motion
    }
}

/// Why a job's timing cannot be run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TimingError {
    /// A preliminary dwell under 1 s.
    #[error("a preliminary dwell of {preliminary_s} s is too short: give at least 1 s")]
    PreliminaryTooShort {
        /// The preliminary dwell, s.
        preliminary_s: f64,
    },
    /// Preliminary positions that are equal, opposite or not on the platform.
    #[error("preliminary positions {0} and {1}: two positions 0–15, neither equal nor opposite")]
    PreliminaryPositions(u8, u8),
    /// A dwell under [`MIN_DWELL_S`].
    #[error("a dwell of {dwell_s} s is too short: give at least {MIN_DWELL_S} s")]
    DwellTooShort {
        /// The dwell, s.
        dwell_s: f64,
    },
    /// A multi-position scheme whose share of the dwell per position is too short.
    #[error("the multi:{n} scheme splits a dwell of {dwell_s} s into {} dwells of {each_s:.2} s; each needs at least {MIN_DWELL_S} s: give a dwell of at least {} s", 2 * .n, MIN_DWELL_S * *.n as f64)]
    MultiTooShort {
        /// The scheme's positions per half.
        n: u8,
        /// The dwell asked, s.
        dwell_s: f64,
        /// Each position's share, s.
        each_s: f64,
    },
}

fn check_timing(t: &Timing) -> Result<(), JobError> {
    if t.preliminary_s.is_nan() || t.preliminary_s < 1.0 {
        return Err(TimingError::PreliminaryTooShort { preliminary_s: t.preliminary_s }.into());
    }
    let [p0, p1] = t.preliminary_positions;
    if p0 >= 16 || p1 >= 16 || crate::scheme::steps_between(p0, p1).is_multiple_of(8) {
        return Err(TimingError::PreliminaryPositions(p0, p1).into());
    }
    Ok(())
}

fn check_dwell(scheme: Scheme, dwell_s: f64) -> Result<(), JobError> {
    if dwell_s.is_nan() || dwell_s < MIN_DWELL_S {
        return Err(TimingError::DwellTooShort { dwell_s }.into());
    }
    // A multi-position scheme splits the dwell over its positions, and each turn and
    // lock costs about a second of the short dwell that follows: each needs the
    // shortest dwell's length, or its data are too few to solve.
    if let Scheme::Multi(n) = scheme {
        let each = crate::scheme::plan(scheme, 0, dwell_s)
            .iter()
            .map(|d| d.dwell_s)
            .fold(f64::INFINITY, f64::min);
        if each < MIN_DWELL_S {
            return Err(TimingError::MultiTooShort { n, dwell_s, each_s: each }.into());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::site::Latitude;

    fn spec(lat: f64) -> JobSpec {
        let site = Site::at(Latitude::from_deg(lat).unwrap());
        JobSpec::new(site, Scheme::Classic, Profile::named("dup4").unwrap())
    }

    #[test]
    fn a_job_is_checked_and_planned_once() {
        let j = Job::new(spec(55.7)).unwrap();
        assert_eq!(j.dwell_s(), 230.0);
        assert!(j.stop().is_none());
        let b = j.a_priori().unwrap();
        assert!(b.p90_deg > 0.1 && b.p90_deg < 0.15, "{}", b.p90_deg);
        // A target plans the dwell and the stop rule, the limit twice the plan.
        let t = JobSpec {
            until: Until::Target {
                target_deg: 10.0 / 60.0,
                confidence: Confidence::P90,
                max_time_s: None,
            },
            timing: Timing::fast(crate::scheme::FAST_PRELIMINARY_S),
            ..spec(55.7)
        };
        let j = Job::new(t).unwrap();
        let r = j.stop().unwrap();
        assert!((r.max_time_s - 2.0 * j.expected_device_time_s()).abs() < 1e-9);
        assert!(j.dwell_s() < 230.0);
        // Refused before any unit is touched.
        let bad = |s: JobSpec| Job::new(s).unwrap_err();
        let auto = Site { lat_auto: true, ..spec(55.7).site };
        assert_eq!(bad(JobSpec { site: auto, ..spec(55.7) }), JobError::LatAutoScheme);
        let e = bad(JobSpec { until: Until::Dwell { dwell_s: 1.0 }, ..spec(55.7) });
        assert!(e.to_string().contains("too short"), "{e}");
        let e = bad(JobSpec {
            scheme: Scheme::Multi(16),
            until: Until::Dwell { dwell_s: 20.0 },
            ..spec(55.7)
        });
        assert!(e.to_string().contains("multi:16"), "{e}");
        let mut t = spec(55.7);
        t.timing.preliminary_positions = [0, 8];
        assert!(matches!(bad(t), JobError::Timing(_)));
        let far = JobSpec {
            until: Until::Target {
                target_deg: 0.1 / 60.0,
                confidence: Confidence::P90,
                max_time_s: None,
            },
            ..spec(70.0)
        };
        assert!(matches!(bad(far), JobError::Target(_)));
        let e = bad(JobSpec { until: Until::MaxTime { max_time_s: 20.0 }, ..spec(55.7) });
        assert!(matches!(e, JobError::MaxTime(_)), "{e}");
    }
}
