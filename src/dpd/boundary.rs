//! Boundaries: how displacements and velocities wrap (periodic, Lees–Edwards, open faces).
//!
//! The box is [0, L_x) × [0, L_y) × [0, L_z). Periodic images sit at r + n∘L.
//! Lees–Edwards (Lees & Edwards, J. Phys. C 5, 1921 (1972)), simple shear with flow x and
//! gradient y: the image across the y faces at r + L_y ŷ is shifted by δ = γ̇ L_y t in x
//! and moves with +γ̇ L_y in x, so the streaming velocity is v_x = γ̇ (y − L_y/2).
//! A face may also be *open* (no interactions across it, no wrapping): for boundary
//! treatments that move material themselves (the ABC of `dpd::abc`).
//!
//! **Dimension** (docs/design.md §3). A 2D box ([`Boundary::new_2d`]) is the x–y plane:
//! every bead has z = 0 and v_z = 0, the z "faces" are open (no images in z, so the cell
//! list is one layer of cells), and its unit depth L_z = 1 makes the volume the area
//! L_x L_y, so stresses are per unit area. Both dimensions run the same code.

use crate::error::{finite, positive, Error};

/// The kind of boundary of a box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoundaryKind {
    /// Periodic in all (non-open) directions.
    Periodic,
    /// Lees–Edwards simple shear, v_x = γ̇ (y − L_y/2): flow x, gradient y, rate γ̇.
    LeesEdwards {
        /// Shear rate γ̇.
        shear_rate: f64,
    },
}

/// The boundary of a box: its edge lengths, kind, open faces and the Lees–Edwards offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Boundary {
    lengths: [f64; 3],
    kind: BoundaryKind,
    open: [bool; 3],
    /// Lees–Edwards image offset δ ∈ [0, L_x).
    offset: f64,
    /// Image velocity gradient G (row-major; zero unless set): the periodic image of a
    /// bead displaced by s moves with v + G·s (generalised Lees–Edwards velocity shift,
    /// used by the ABC of `dpd::abc` with G = L).
    image_gradient: [[f64; 3]; 3],
    /// Spatial dimension d: 3, or 2 (the x–y plane, z open and unused).
    dim: u8,
}

impl Boundary {
    /// A 3D boundary of edge lengths `lengths` (each > 0).
    pub fn new(lengths: [f64; 3], kind: BoundaryKind) -> Result<Self, Error> {
        for l in lengths {
            positive(l, "box length")?;
        }
        let b = Boundary {
            lengths,
            kind,
            open: [false; 3],
            offset: 0.0,
            image_gradient: [[0.0; 3]; 3],
            dim: 3,
        };
        b.check_kind(kind)?;
        Ok(b)
    }

    /// A 2D boundary: the x–y plane [0, L_x) × [0, L_y) (each > 0), z open (no images in
    /// z) and of unit depth, so that [`Self::volume`] is the area L_x L_y and the
    /// Irving–Kirkwood stress is per unit area. Beads of a 2D box keep z = 0, v_z = 0.
    pub fn new_2d(lengths: [f64; 2], kind: BoundaryKind) -> Result<Self, Error> {
        let mut b = Boundary::new([lengths[0], lengths[1], 1.0], kind)?;
        b.dim = 2;
        b.open[2] = true;
        Ok(b)
    }

    /// A boundary of dimension `dim` (2 or 3); for 2, `lengths[2]` is ignored
    /// ([`Self::new_2d`]). Errors on another dimension.
    pub fn with_dimension(
        dim: usize,
        lengths: [f64; 3],
        kind: BoundaryKind,
    ) -> Result<Self, Error> {
        match dim {
            2 => Boundary::new_2d([lengths[0], lengths[1]], kind),
            3 => Boundary::new(lengths, kind),
            _ => Err(Error::InvalidParameter {
                name: "dimension",
                reason: "must be 2 or 3",
            }),
        }
    }

    /// The spatial dimension d (2 or 3).
    #[inline]
    pub fn dimension(&self) -> usize {
        self.dim as usize
    }

    /// `true` for a 2D (x–y plane) boundary.
    #[inline]
    pub fn is_2d(&self) -> bool {
        self.dim == 2
    }

    fn check_kind(&self, kind: BoundaryKind) -> Result<(), Error> {
        if let BoundaryKind::LeesEdwards { shear_rate } = kind {
            finite(shear_rate, "shear_rate")?;
            if self.open[0] || self.open[1] {
                return Err(Error::InvalidParameter {
                    name: "open",
                    reason: "Lees–Edwards needs periodic x and y faces",
                });
            }
        }
        Ok(())
    }

    /// Edge lengths (L_x, L_y, L_z).
    #[inline]
    pub fn lengths(&self) -> [f64; 3] {
        self.lengths
    }

    /// Volume L_x L_y L_z (in 2D the area L_x L_y: the depth is 1).
    #[inline]
    pub fn volume(&self) -> f64 {
        self.lengths[0] * self.lengths[1] * self.lengths[2]
    }

    /// The boundary kind.
    #[inline]
    pub fn kind(&self) -> BoundaryKind {
        self.kind
    }

    /// Changes the kind (e.g. switches on Lees–Edwards shear after equilibration). The
    /// offset δ is kept.
    pub fn set_kind(&mut self, kind: BoundaryKind) -> Result<(), Error> {
        self.check_kind(kind)?;
        self.kind = kind;
        Ok(())
    }

    /// Which faces are open (`open[d]`: no wrapping and no interactions across the d faces).
    #[inline]
    pub fn open(&self) -> [bool; 3] {
        self.open
    }

    /// Opens or closes faces. Lees–Edwards requires periodic x and y. In 2D the z faces
    /// stay open whatever `open[2]` says (there are no images in z).
    pub fn set_open(&mut self, open: [bool; 3]) -> Result<(), Error> {
        let old = self.open;
        self.open = open;
        if self.is_2d() {
            self.open[2] = true;
        }
        if let Err(e) = self.check_kind(self.kind) {
            self.open = old;
            return Err(e);
        }
        Ok(())
    }

    /// The shear rate γ̇ (0 unless Lees–Edwards).
    #[inline]
    pub fn shear_rate(&self) -> f64 {
        match self.kind {
            BoundaryKind::Periodic => 0.0,
            BoundaryKind::LeesEdwards { shear_rate } => shear_rate,
        }
    }

    /// `true` if images move relative to the box (a Lees–Edwards shear rate or an image
    /// gradient G): only then does [`Self::image_velocity_shift`] give non-zero shifts.
    #[inline]
    pub fn has_image_velocities(&self) -> bool {
        self.shear_rate() != 0.0 || self.image_gradient != [[0.0; 3]; 3]
    }

    /// The image velocity gradient G (zero unless set by [`Self::set_image_gradient`]).
    #[inline]
    pub fn image_gradient(&self) -> [[f64; 3]; 3] {
        self.image_gradient
    }

    /// Sets the image velocity gradient G: the image of a bead displaced by a box vector
    /// s moves with v + G·s in the dissipative force, and a bead wrapped by Δr gets
    /// v + G·Δr, so peculiar velocities relative to v₀ = G·(r − c) are continuous across
    /// the faces (the generalised Lees–Edwards *velocity* shift of the ABC, `dpd::abc`;
    /// image positions are not shifted by G). Combined with Lees–Edwards, the image across
    /// the y faces is displaced by the offset δ and moves with (my γ̇ L_y, 0, 0) + G·s: the
    /// ABC puts the shear part L_xy of a general gradient into the Lees–Edwards images and
    /// the rest into G. In 2D, G must lie in the plane (its z row and column zero).
    pub fn set_image_gradient(&mut self, g: [[f64; 3]; 3]) -> Result<(), Error> {
        for row in g {
            for x in row {
                finite(x, "image gradient")?;
            }
        }
        if self.is_2d() && (g[2] != [0.0; 3] || g.iter().any(|row| row[2] != 0.0)) {
            return Err(Error::InvalidParameter {
                name: "image gradient",
                reason: "a 2D box needs an in-plane gradient (z row and column zero)",
            });
        }
        self.image_gradient = g;
        Ok(())
    }

    /// The velocity of the image of a bead displaced by `shift` relative to the bead,
    /// crossing `my` y faces: (my γ̇ L_y, 0, 0) + G·shift.
    #[inline(always)]
    pub fn image_velocity_shift(&self, shift: [f64; 3], my: f64) -> [f64; 3] {
        let g = &self.image_gradient;
        [
            my * self.image_velocity()
                + g[0][0] * shift[0]
                + g[0][1] * shift[1]
                + g[0][2] * shift[2],
            g[1][0] * shift[0] + g[1][1] * shift[1] + g[1][2] * shift[2],
            g[2][0] * shift[0] + g[2][1] * shift[1] + g[2][2] * shift[2],
        ]
    }

    /// The velocity change G·(r_new − r_old) of a wrap from `old` to `new` (zero unless an
    /// image gradient is set); add it to all velocity-like arrays of the bead.
    #[inline(always)]
    pub fn wrap_velocity_change(&self, old: [f64; 3], new: [f64; 3]) -> [f64; 3] {
        let d = [new[0] - old[0], new[1] - old[1], new[2] - old[2]];
        let g = &self.image_gradient;
        [
            g[0][0] * d[0] + g[0][1] * d[1] + g[0][2] * d[2],
            g[1][0] * d[0] + g[1][1] * d[1] + g[1][2] * d[2],
            g[2][0] * d[0] + g[2][1] * d[1] + g[2][2] * d[2],
        ]
    }

    /// The Lees–Edwards image offset δ ∈ [0, L_x).
    #[inline]
    pub fn offset(&self) -> f64 {
        self.offset
    }

    /// Sets the Lees–Edwards offset (wrapped into [0, L_x)); for restoring a saved state.
    pub fn set_offset(&mut self, offset: f64) -> Result<(), Error> {
        finite(offset, "offset")?;
        self.offset = wrap_into(offset, self.lengths[0]);
        Ok(())
    }

    /// Advances the Lees–Edwards offset by γ̇ L_y Δt.
    #[inline]
    pub fn advance(&mut self, dt: f64) {
        let g = self.shear_rate();
        if g != 0.0 {
            self.offset = wrap_into(self.offset + g * self.lengths[1] * dt, self.lengths[0]);
        }
    }

    /// The velocity jump of the upper y image, γ̇ L_y (in x).
    #[inline]
    pub fn image_velocity(&self) -> f64 {
        self.shear_rate() * self.lengths[1]
    }

    /// Minimum-image displacement r_i − r_j from `d` = r_i − r_j (raw), and the number of
    /// y images crossed `ny` (so that the image velocity of j is v_j + ny γ̇ L_y x̂).
    #[inline]
    pub fn minimum_image(&self, d: [f64; 3]) -> ([f64; 3], f64) {
        let [lx, ly, lz] = self.lengths;
        let mut d = d;
        let mut ny = 0.0;
        if !self.open[1] {
            ny = nearest_integer(d[1] / ly);
            d[1] -= ny * ly;
            // j's image at r_j + ny L_y ŷ is shifted by ny δ in x.
            d[0] -= ny * self.offset;
        }
        if !self.open[0] {
            d[0] -= nearest_integer(d[0] / lx) * lx;
        }
        if !self.open[2] {
            d[2] -= nearest_integer(d[2] / lz) * lz;
        }
        (d, ny)
    }

    /// [`Self::minimum_image`] where only separations shorter than `rc` matter
    /// (rc ≤ L/3 along periodic directions, as the cell grid guarantees): the image
    /// numbers come from multiplications by 1/L instead of divisions. Wherever either
    /// result is shorter than rc both are the same bits (the image number is then
    /// unambiguous: d/L is ≥ 1/6 from a half-integer); elsewhere both are ≥ rc long.
    #[inline(always)]
    pub fn minimum_image_within(&self, d: [f64; 3], rc: f64) -> [f64; 3] {
        debug_assert!(
            (0..3).all(|k| self.open[k] || rc <= self.lengths[k] / 3.0),
            "rc must be at most L/3"
        );
        let [lx, ly, lz] = self.lengths;
        let mut d = d;
        if !self.open[1] {
            let ny = nearest_integer(d[1] * (1.0 / ly));
            d[1] -= ny * ly;
            d[0] -= ny * self.offset;
        }
        if !self.open[0] {
            d[0] -= nearest_integer(d[0] * (1.0 / lx)) * lx;
        }
        if !self.open[2] {
            d[2] -= nearest_integer(d[2] * (1.0 / lz)) * lz;
        }
        d
    }

    /// [`Self::minimum_image`] for two beads inside the box (|d_k| < L_k along periodic
    /// directions, as after every wrap): compare-and-shift instead of divisions.
    #[inline(always)]
    pub fn minimum_image_inside(&self, d: [f64; 3]) -> [f64; 3] {
        let [lx, ly, lz] = self.lengths;
        let [mut dx, mut dy, mut dz] = d;
        if !self.open[1] {
            if dy > 0.5 * ly {
                dy -= ly;
                dx -= self.offset;
            } else if dy < -0.5 * ly {
                dy += ly;
                dx += self.offset;
            }
        }
        if !self.open[0] {
            // |dx| < L_x + δ < 2 L_x: at most two shifts.
            for _ in 0..2 {
                if dx > 0.5 * lx {
                    dx -= lx;
                } else if dx < -0.5 * lx {
                    dx += lx;
                }
            }
        }
        if !self.open[2] {
            if dz > 0.5 * lz {
                dz -= lz;
            } else if dz < -0.5 * lz {
                dz += lz;
            }
        }
        [dx, dy, dz]
    }

    /// Minimum-image relative velocity v_i − v_j given the `ny` of [`Self::minimum_image`].
    #[inline]
    pub fn relative_velocity(&self, dv: [f64; 3], ny: f64) -> [f64; 3] {
        [dv[0] - ny * self.image_velocity(), dv[1], dv[2]]
    }

    /// Streaming velocity of the boundary at r: γ̇ (y − L_y/2) x̂ for Lees–Edwards, else 0.
    #[inline]
    pub fn streaming_velocity(&self, r: [f64; 3]) -> [f64; 3] {
        [self.shear_rate() * (r[1] - 0.5 * self.lengths[1]), 0.0, 0.0]
    }

    /// Wraps a bead back into the box, applying the Lees–Edwards shift to its position
    /// and to the velocity-like arrays `vx` (each shifted by −ny γ̇ L_y). Returns the
    /// number of y images crossed.
    #[inline]
    pub fn wrap(&self, r: &mut [f64; 3], vx: &mut [f64]) -> f64 {
        let [lx, ly, lz] = self.lengths;
        let mut ny = 0.0;
        if !self.open[1] && (r[1] < 0.0 || r[1] >= ly) {
            ny = libm::floor(r[1] / ly);
            r[1] -= ny * ly;
            r[0] -= ny * self.offset;
            let dv = ny * self.image_velocity();
            for v in vx.iter_mut() {
                *v -= dv;
            }
            if r[1] >= ly {
                r[1] = 0.0;
            }
        }
        if !self.open[0] && (r[0] < 0.0 || r[0] >= lx) {
            r[0] = wrap_into(r[0], lx);
        }
        if !self.open[2] && (r[2] < 0.0 || r[2] >= lz) {
            r[2] = wrap_into(r[2], lz);
        }
        ny
    }
}

/// The integer nearest to x (halves away from zero), for |x| < 2⁶³; 0 for NaN. A cast
/// instead of `libm::floor`, which is a function call in the hot bond loop.
#[inline(always)]
pub fn nearest_integer(x: f64) -> f64 {
    let h = if x >= 0.0 { 0.5 } else { -0.5 };
    ((x + h) as i64) as f64
}

/// x wrapped into [0, l).
#[inline]
pub fn wrap_into(x: f64, l: f64) -> f64 {
    let mut y = x - libm::floor(x / l) * l;
    if y >= l {
        y = 0.0;
    }
    if y < 0.0 {
        y = 0.0;
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `minimum_image_within` (multiplications) against `minimum_image` (divisions):
    /// the same bits wherever either result is shorter than r_c, for separations of up
    /// to several box lengths, with and without a Lees–Edwards offset, at r_c = L_z/3.
    #[test]
    fn minimum_image_within_matches_minimum_image_inside_the_cutoff() {
        let mut rng = crate::rng::CounterRng::new(3, 2);
        for kind in [
            BoundaryKind::Periodic,
            BoundaryKind::LeesEdwards { shear_rate: 0.7 },
        ] {
            let mut b = Boundary::new([7.0, 9.0, 3.0], kind).unwrap();
            if kind != BoundaryKind::Periodic {
                b.set_offset(2.9).unwrap();
            }
            let rc = 1.0;
            let mut inside = 0;
            for _ in 0..20_000 {
                let d: [f64; 3] =
                    core::array::from_fn(|c| (rng.uniform() - 0.5) * 5.0 * b.lengths()[c]);
                let (exact, _) = b.minimum_image(d);
                let fast = b.minimum_image_within(d, rc);
                let len2 = |v: [f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
                if len2(exact) < rc * rc || len2(fast) < rc * rc {
                    inside += 1;
                    assert_eq!(exact.map(f64::to_bits), fast.map(f64::to_bits), "{d:?}");
                }
            }
            assert!(inside > 100, "{inside}");
        }
    }

    #[test]
    fn lees_edwards_wrap_matches_minimum_image() {
        let mut b = Boundary::new(
            [5.0, 4.0, 3.0],
            BoundaryKind::LeesEdwards { shear_rate: 0.3 },
        )
        .unwrap();
        b.advance(7.0); // δ = 0.3·4·7 = 8.4 → 3.4
        assert!((b.offset() - 3.4).abs() < 1e-12);
        // A bead leaving through the top re-enters at the bottom, shifted by −δ in x,
        // with its velocity reduced by γ̇ L_y.
        let mut r = [1.0, 4.2, 1.0];
        let mut v = [0.5];
        let ny = b.wrap(&mut r, &mut v);
        assert_eq!(ny, 1.0);
        assert!((r[1] - 0.2).abs() < 1e-12);
        assert!((r[0] - wrap_into(1.0 - 3.4, 5.0)).abs() < 1e-12);
        assert!((v[0] - (0.5 - 1.2)).abs() < 1e-12);
        // Its displacement to a bead near it is unchanged by the wrap.
        let other = [1.1, 3.9, 1.0];
        let (d0, _) = b.minimum_image([1.0 - other[0], 4.2 - other[1], 0.0]);
        let (d1, ny1) = b.minimum_image([r[0] - other[0], r[1] - other[1], 0.0]);
        assert!((d0[0] - d1[0]).abs() < 1e-12 && (d0[1] - d1[1]).abs() < 1e-12);
        assert_eq!(ny1, -1.0);
        // And so is the relative velocity to a bead at rest.
        let dv = b.relative_velocity([v[0], 0.0, 0.0], ny1);
        assert!((dv[0] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn bad_boundaries_are_errors() {
        assert!(Boundary::new([0.0, 1.0, 1.0], BoundaryKind::Periodic).is_err());
        assert!(Boundary::new([1.0, f64::NAN, 1.0], BoundaryKind::Periodic).is_err());
        assert!(Boundary::new(
            [1.0, 1.0, 1.0],
            BoundaryKind::LeesEdwards {
                shear_rate: f64::INFINITY
            }
        )
        .is_err());
        let mut b = Boundary::new(
            [1.0, 1.0, 1.0],
            BoundaryKind::LeesEdwards { shear_rate: 1.0 },
        )
        .unwrap();
        assert!(b.set_open([false, true, false]).is_err());
        assert_eq!(b.open(), [false; 3]);
    }
}
