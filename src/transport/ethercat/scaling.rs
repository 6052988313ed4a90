//! A drive's conversions between its position counts, velocity units and
//! thousandths of rated torque and the joint's SI units (made from its
//! section by `Scaling::of`, in `section.rs`).

/// A drive's conversions between its counts and thousandths and the
/// joint's SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaling {
    /// Joint radians per count (direction included).
    pub rad_per_count: f64,
    /// Joint rad/s per unit of the drive's velocity 0x606C (direction
    /// included).
    pub rad_s_per_unit: f64,
    /// The count at zero angle.
    pub zero: i64,
    /// Joint N.m per thousandth of rated torque (direction included).
    pub nm_per_permille: f64,
}

impl Scaling {
    /// Joint angle, rad, of position count `c`.
    pub fn angle(&self, c: i32) -> f64 {
        (i64::from(c) - self.zero) as f64 * self.rad_per_count
    }

    /// Joint velocity, rad/s, of `v` in the drive's velocity unit.
    pub fn velocity(&self, v: i32) -> f64 {
        f64::from(v) * self.rad_s_per_unit
    }

    /// Joint torque, N.m, of `t` thousandths of rated torque.
    pub fn torque(&self, t: i16) -> f64 {
        f64::from(t) * self.nm_per_permille
    }

    /// The target torque 0x6071 of a joint torque, N.m: thousandths of
    /// rated torque, rounded, within ±`max_permille`.
    pub fn target(&self, nm: f64, max_permille: i16) -> i16 {
        let t = (nm / self.nm_per_permille).round();
        if t.is_nan() {
            return 0;
        }
        t.clamp(-f64::from(max_permille), f64::from(max_permille)) as i16
    }

    /// The position count of joint angle `rad`.
    pub fn count(&self, rad: f64) -> i64 {
        (rad / self.rad_per_count).round() as i64 + self.zero
    }
}
