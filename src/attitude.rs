//! Attitude conventions shared by the solver and the simulated unit.
//!
//! - World frame ENU (east, north, up).
//! - Housing (body) frame FLU: x forward along the reference axis, y left, z up
//!   (normal to the housing base; the platform turns about it).
//! - Heading ψ: true azimuth of the reference axis, clockwise from north.
//!   Pitch θ: elevation of the reference axis, nose up positive.
//!   Roll γ: about the reference axis, right side down positive.
//!   `C_b^n = Rz(−ψ)·B0·Ry(−θ)·Rx(γ)`.
//! - Platform angle α: clockwise seen from above, from the reference axis. The gyro
//!   SA and accelerometer A lie along `s(α) = (cos α, −sin α, 0)` in the body;
//!   accelerometer B along `w(α) = (−sin α, −cos α, 0)`, 90° clockwise of the SA.

use nalgebra::{Matrix3, Vector3};

/// Housing attitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// Heading, rad, clockwise from true north.
    pub heading_rad: f64,
    /// Pitch, rad, nose up positive.
    pub pitch_rad: f64,
    /// Roll, rad, right side down positive.
    pub roll_rad: f64,
}

impl Attitude {
    /// Body (FLU) → world (ENU) rotation.
    pub fn body_to_enu(&self) -> Matrix3<f64> {
        let (sp, cp) = self.heading_rad.sin_cos();
        // Rz(−ψ) in ENU: clockwise about up by ψ.
        let rz = Matrix3::new(cp, sp, 0.0, -sp, cp, 0.0, 0.0, 0.0, 1.0);
        // B0: forward = north, left = west, up = up.
        let b0 = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let (st, ct) = (-self.pitch_rad).sin_cos();
        let ry = Matrix3::new(ct, 0.0, st, 0.0, 1.0, 0.0, -st, 0.0, ct);
        let (sg, cg) = self.roll_rad.sin_cos();
        let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cg, -sg, 0.0, sg, cg);
        rz * b0 * ry * rx
    }

    /// The up direction in body coordinates: (sin θ, cos θ sin γ, cos θ cos γ).
    pub fn up_in_body(&self) -> Vector3<f64> {
        let (st, ct) = self.pitch_rad.sin_cos();
        let (sg, cg) = self.roll_rad.sin_cos();
        Vector3::new(st, ct * sg, ct * cg)
    }
}

/// SA (and accelerometer A) direction in the body at platform angle `alpha_rad`.
pub fn sa_in_body(alpha_rad: f64) -> Vector3<f64> {
    Vector3::new(alpha_rad.cos(), -alpha_rad.sin(), 0.0)
}

/// Accelerometer B direction in the body at platform angle `alpha_rad`.
pub fn accel_b_in_body(alpha_rad: f64) -> Vector3<f64> {
    Vector3::new(-alpha_rad.sin(), -alpha_rad.cos(), 0.0)
}

/// Heading from the north direction in body coordinates and the up direction in
/// body coordinates: ψ = atan2(F·east, F·north), east = north × up. Neither vector
/// needs unit length; only `north`'s F and L components and `up` are used, the U
/// component of north following from north ⟂ up.
pub fn heading_from_north_in_body(n_f: f64, n_l: f64, up: &Vector3<f64>) -> f64 {
    let n_u = -(n_f * up.x + n_l * up.y) / up.z;
    let e_f = n_l * up.z - n_u * up.y;
    e_f.atan2(n_f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conventions() {
        let a = Attitude { heading_rad: 30f64.to_radians(), pitch_rad: 0.0, roll_rad: 0.0 };
        let c = a.body_to_enu();
        let f = c * Vector3::x();
        assert!((f - Vector3::new(0.5, 3f64.sqrt() / 2.0, 0.0)).norm() < 1e-12);
        // Pitch up lifts the nose; roll right side down lifts the left side.
        let t = Attitude { heading_rad: 1.0, pitch_rad: 0.1, roll_rad: 0.2 };
        let c = t.body_to_enu();
        assert!((c * Vector3::x()).z > 0.0);
        assert!((c * Vector3::y()).z > 0.0);
        assert!((c.transpose() * Vector3::z() - t.up_in_body()).norm() < 1e-12);
        // SA at 90° points to the right of the reference axis.
        assert!((sa_in_body(std::f64::consts::FRAC_PI_2) + Vector3::y()).norm() < 1e-12);
        let north = c.transpose() * Vector3::y();
        let h = heading_from_north_in_body(north.x * 3.0, north.y * 3.0, &t.up_in_body());
        assert!((h - 1.0).abs() < 1e-12);
    }
}
