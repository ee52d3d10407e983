//! The 2D domain: an axis-aligned box, periodic in x and/or y. Displacements between
//! particles follow the minimum-image convention in the periodic directions; positions
//! are wrapped back into the box after each drift.

use crate::error::{finite, Error};
use glam::DVec2;

/// An axis-aligned box `[lo, hi)` with optional periodicity per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    lo: DVec2,
    hi: DVec2,
    periodic: [bool; 2],
}

impl Domain {
    /// The box `[lo, hi)`, periodic in x if `periodic_x`, in y if `periodic_y`
    /// (`lo < hi` componentwise, all finite).
    pub fn new(lo: DVec2, hi: DVec2, periodic_x: bool, periodic_y: bool) -> Result<Self, Error> {
        for v in [lo.x, lo.y, hi.x, hi.y] {
            finite(v, "domain bounds")?;
        }
        if hi.x <= lo.x || hi.y <= lo.y {
            return Err(Error::InvalidParameter {
                name: "domain",
                reason: "hi must exceed lo in x and y",
            });
        }
        Ok(Domain {
            lo,
            hi,
            periodic: [periodic_x, periodic_y],
        })
    }

    /// The unbounded, non-periodic plane (for the free-standing gradient of
    /// [`crate::sph::gradient::velocity_gradients`]; a solver needs a finite box).
    pub const fn unbounded() -> Self {
        Domain {
            lo: DVec2::splat(f64::NEG_INFINITY),
            hi: DVec2::splat(f64::INFINITY),
            periodic: [false, false],
        }
    }

    /// Lower corner.
    #[inline]
    pub fn lo(&self) -> DVec2 {
        self.lo
    }

    /// Upper corner.
    #[inline]
    pub fn hi(&self) -> DVec2 {
        self.hi
    }

    /// Box lengths hi − lo.
    #[inline]
    pub fn length(&self) -> DVec2 {
        self.hi - self.lo
    }

    /// Periodicity per axis `[x, y]`.
    #[inline]
    pub fn periodic(&self) -> [bool; 2] {
        self.periodic
    }

    /// `true` for a finite box.
    #[inline]
    pub fn is_bounded(&self) -> bool {
        self.lo.is_finite() && self.hi.is_finite()
    }

    /// The minimum image of a displacement `d`: in a periodic direction of length L,
    /// shifted by ±L into [−L/2, L/2]. Exactly antisymmetric: image(−d) = −image(d)
    /// (except at exactly |d| = L/2), so pair forces stay antisymmetric.
    #[inline]
    pub fn min_image(&self, mut d: DVec2) -> DVec2 {
        if self.periodic[0] {
            let l = self.hi.x - self.lo.x;
            if d.x > 0.5 * l {
                d.x -= l;
            } else if d.x < -0.5 * l {
                d.x += l;
            }
        }
        if self.periodic[1] {
            let l = self.hi.y - self.lo.y;
            if d.y > 0.5 * l {
                d.y -= l;
            } else if d.y < -0.5 * l {
                d.y += l;
            }
        }
        d
    }

    /// Wraps `x` into the box along the periodic directions.
    #[inline]
    pub fn wrap(&self, mut x: DVec2) -> DVec2 {
        if self.periodic[0] {
            let l = self.hi.x - self.lo.x;
            x.x = self.lo.x + (x.x - self.lo.x).rem_euclid_(l);
        }
        if self.periodic[1] {
            let l = self.hi.y - self.lo.y;
            x.y = self.lo.y + (x.y - self.lo.y).rem_euclid_(l);
        }
        x
    }

    /// `true` if `x` lies in `[lo, hi)` (the periodic directions included, after a wrap).
    #[inline]
    pub fn contains(&self, x: DVec2) -> bool {
        x.x >= self.lo.x && x.x < self.hi.x && x.y >= self.lo.y && x.y < self.hi.y
    }
}

/// `rem_euclid` without std (libm has `fmod`): the result lies in `[0, l)`.
trait RemEuclid {
    fn rem_euclid_(self, l: f64) -> f64;
}

impl RemEuclid for f64 {
    #[inline]
    fn rem_euclid_(self, l: f64) -> f64 {
        if (0.0..l).contains(&self) {
            return self;
        }
        let r = libm::fmod(self, l);
        let r = if r < 0.0 { r + l } else { r };
        // r + l can round up to l for tiny negative r.
        if r >= l {
            0.0
        } else {
            r
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_and_wrap() {
        let d = Domain::new(DVec2::ZERO, DVec2::new(1.0, 2.0), true, false).unwrap();
        let a = d.min_image(DVec2::new(0.9, 1.5));
        assert!((a.x + 0.1).abs() < 1e-15 && a.y == 1.5);
        assert_eq!(d.min_image(DVec2::new(-0.9, -1.5)), -a);
        let w = d.wrap(DVec2::new(-0.25, 3.0));
        assert!((w.x - 0.75).abs() < 1e-15 && w.y == 3.0);
        assert!(!d.contains(w));
        assert!(d.contains(d.wrap(DVec2::new(-1e-18, 0.5))));
        assert!(Domain::new(DVec2::ZERO, DVec2::new(0.0, 1.0), true, true).is_err());
        assert!(Domain::new(DVec2::ZERO, DVec2::new(f64::NAN, 1.0), true, true).is_err());
    }
}
