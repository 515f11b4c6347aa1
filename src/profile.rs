//! Instrument profiles: the a priori error figures of a gyro/platform/accelerometer
//! combination, as the paper gives them, in one place for the solver's error budget
//! and the simulated unit's physics (`docs/simulator.md`, `docs/error-budget.md`).

use serde::{Deserialize, Serialize};

/// The profile's figures from one table: each field with its documentation and its
/// one-line meaning, so the struct, [`PARAMS`], [`Profile::set`] and
/// [`Profile::values`] cannot disagree.
macro_rules! profile_params {
    ($( $(#[$m:meta])* $field:ident: $help:literal, )*) => {
        /// A priori error figures. Every σ is 1σ unless its name says otherwise.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct Profile {
            /// Profile name.
            pub name: String,
            $( $(#[$m])* pub $field: f64, )*
        }

        /// How many figures a profile has.
        pub const N_PARAMS: usize = [$(stringify!($field)),*].len();

        /// Every parameter `--set KEY=VALUE` and a profile file take, with its meaning.
        pub const PARAMS: [(&str, &str); N_PARAMS] = [$((stringify!($field), $help),)*];

        impl Profile {
            fn slot(&mut self, key: &str) -> Option<&mut f64> {
                match key {
                    $(stringify!($field) => Some(&mut self.$field),)*
                    _ => None,
                }
            }

            /// Every parameter's value, in the order of [`PARAMS`].
            pub fn values(&self) -> [(&'static str, f64); N_PARAMS] {
                [$((stringify!($field), self.$field),)*]
            }
        }
    };
}

profile_params! {
    /// Residual gyro drift of the two-position estimate ΔΘ/(2T) after SA reversal,
    /// °/h, 1σ, at dwell `drift_ref_dwell_s` per position (the paper's "0.01 °/h").
    drift_resid_deg_h: "residual gyro drift of the two-position estimate, °/h, 1σ, at drift_ref_dwell_s",
    /// Dwell per position at which `drift_resid_deg_h` holds, s.
    drift_ref_dwell_s: "dwell per position at which drift_resid_deg_h holds, s",
    /// Magnetic sensitivity of the gyro, °/h per Oe along the SA.
    mag_sens_deg_h_per_oe: "magnetic sensitivity of the gyro, °/h per Oe along the SA",
    /// Magnetic field, Oe, 1σ per horizontal component (the paper: up to 0.8 Oe on a vehicle).
    mag_field_oe: "magnetic field, Oe, 1σ per horizontal component",
    /// Residual accelerometer bias that does not cancel between positions (changes at
    /// every turn of the platform), g₀, 1σ (the paper's Δa0/g).
    accel_bias_g: "accelerometer bias that changes at every turn, g₀, 1σ",
    /// Accelerometer white noise density, g₀/√Hz.
    accel_noise_g_rthz: "accelerometer white noise, g₀/√Hz",
    /// Error of each position's platform angle as the solver knows it (encoder and
    /// platform geometry), arcsec, 1σ, independent per position.
    platform_sigma_arcsec: "error of each position's platform angle, arcsec, 1σ",
    /// Half-width of the clutch's indexing error of each position, arcsec (uniform).
    platform_index_arcsec: "half-width of the clutch's indexing error, arcsec (uniform)",
    /// Linear drift trend, °/h per hour, 1σ (cancelled by symmetric and palindromic schemes).
    trend_deg_h_per_h: "linear drift trend, °/h per hour, 1σ",
    /// Bias random walk, °/h/√h.
    walk_deg_h_rth: "bias random walk, °/h/√h",
    /// Latitude uncertainty, arcsec, 1σ (GNSS 100 m at 3σ ≈ 3.6″ → 1.2″).
    lat_sigma_arcsec: "latitude uncertainty, arcsec, 1σ",
    /// Gyro scale-factor error, ppm, 1σ.
    scale_factor_ppm: "gyro scale-factor error, ppm, 1σ",
}

/// The names `Profile::named` knows.
pub const PROFILE_NAMES: [&str; 3] = ["dup4", "dup4m", "precision"];

impl Profile {
    /// A named profile: `dup4` (the paper's 9A184), `dup4m` (four-frequency DUP-4M,
    /// no magnetic term) or `precision` (the paper's outlook).
    pub fn named(name: &str) -> Option<Profile> {
        let dup4 = Profile {
            name: "dup4".into(),
            drift_resid_deg_h: 0.01,
            drift_ref_dwell_s: 230.0,
            mag_sens_deg_h_per_oe: 0.004,
            mag_field_oe: 0.8,
            accel_bias_g: 1e-4,
            accel_noise_g_rthz: 2e-5,
            platform_sigma_arcsec: 30.0,
            platform_index_arcsec: 5.0,
            trend_deg_h_per_h: 0.1,
            walk_deg_h_rth: 0.02,
            lat_sigma_arcsec: 1.2,
            scale_factor_ppm: 100.0,
        };
        Some(match name {
            "dup4" => dup4,
            "dup4m" => Profile {
                name: "dup4m".into(),
                drift_resid_deg_h: 0.004,
                mag_sens_deg_h_per_oe: 0.0,
                walk_deg_h_rth: 0.01,
                ..dup4
            },
            "precision" => Profile {
                name: "precision".into(),
                drift_resid_deg_h: 0.001,
                mag_sens_deg_h_per_oe: 0.0,
                accel_bias_g: 1e-5,
                accel_noise_g_rthz: 5e-6,
                platform_sigma_arcsec: 10.0,
                platform_index_arcsec: 5.0,
                walk_deg_h_rth: 0.002,
                scale_factor_ppm: 10.0,
                ..dup4
            },
            _ => return None,
        })
    }

    /// Angle random walk N of the gyro, °/√h, such that the two-position estimate
    /// over `drift_ref_dwell_s` per position has σ = `drift_resid_deg_h`:
    /// σ = N/√(2T) ⇒ N = σ·√(2T).
    pub fn arw_deg_rth(&self) -> f64 {
        self.drift_resid_deg_h * (2.0 * self.drift_ref_dwell_s / 3600.0).sqrt()
    }

    /// Set one parameter by name.
    pub fn set(&mut self, key: &str, value: f64) -> Result<(), crate::error::InputError> {
        if !value.is_finite() || !(0.0..=1e6).contains(&value) {
            return Err(format!("{key} = {value}: must be a number from 0 to 1e6").into());
        }
        if key == "drift_ref_dwell_s" && value == 0.0 {
            return Err("drift_ref_dwell_s must be > 0".into());
        }
        let Some(slot) = self.slot(key) else {
            return Err(format!(
                "unknown profile parameter `{key}`; known: {}",
                PARAMS.iter().map(|p| p.0).collect::<Vec<_>>().join(", ")
            )
            .into());
        };
        *slot = value;
        Ok(())
    }

    /// Resolve a profile by name with a clear error listing the names known.
    pub fn by_name(name: &str) -> Result<Profile, crate::error::InputError> {
        Profile::named(name).ok_or_else(|| {
            format!("unknown profile `{name}`; known: {}", PROFILE_NAMES.join(", ")).into()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arw_from_paper_figure() {
        let p = Profile::named("dup4").unwrap();
        assert!((p.arw_deg_rth() - 0.003_575).abs() < 1e-6);
        let mut q = p.clone();
        let e = q.set("nonsense", 1.0).unwrap_err().0;
        assert!(
            e.contains("walk_deg_h_rth") && e.contains("unknown profile parameter `nonsense`"),
            "{e}"
        );
        // Every listed parameter can be set, and `values` names them in order.
        for ((k, _), (v, _)) in PARAMS.iter().zip(p.values()) {
            assert_eq!(*k, v);
            q.set(k, 1.0).unwrap();
        }
        assert!(q.set("mag_field_oe", f64::NAN).is_err());
        q.set("mag_field_oe", 0.5).unwrap();
        assert_eq!(q.mag_field_oe, 0.5);
    }
}
