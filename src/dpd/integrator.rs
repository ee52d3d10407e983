//! Groot–Warren modified velocity Verlet (Groot & Warren, J. Chem. Phys. 107, 4423
//! (1997), eq. 16):
//!
//! r(t+Δt) = r + Δt v + ½Δt² f
//! ṽ(t+Δt) = v + λ Δt f
//! f(t+Δt) = f(r(t+Δt), ṽ(t+Δt))
//! v(t+Δt) = v + ½Δt (f + f(t+Δt))
//!
//! λ = ½ is plain velocity Verlet. In memory: the drift stores the half-kicked
//! v + ½Δt f in `v` and ṽ = that + (λ − ½)Δt f in `w`; the kick adds ½Δt f(t+Δt).

use super::boundary::Boundary;
use super::soa::Arrays;
use crate::error::Error;

/// First half of the step for slots 0..n: drift, half kick, prediction ṽ, and wrapping
/// into the box (with the Lees–Edwards shifts of position and velocities). The boundary
/// must already carry the offset of time t + Δt.
pub(crate) fn drift(
    a: &mut Arrays<'_>,
    n: usize,
    b: &Boundary,
    dt: f64,
    lambda: f64,
) -> Result<(), Error> {
    let h = 0.5 * dt;
    let h2 = 0.5 * dt * dt;
    let p = (lambda - 0.5) * dt;
    // λ = ½: ṽ = v, the w arrays are not used.
    let with_w = lambda != 0.5;
    let [lx, ly, lz] = b.lengths();
    let mut finite = true;
    for k in 0..n {
        let (fx, fy, fz) = (a.fx[k], a.fy[k], a.fz[k]);
        let mut r = [
            a.x[k] + dt * a.vx[k] + h2 * fx,
            a.y[k] + dt * a.vy[k] + h2 * fy,
            a.z[k] + dt * a.vz[k] + h2 * fz,
        ];
        let vx = a.vx[k] + h * fx;
        let mut vy = a.vy[k] + h * fy;
        let mut vz = a.vz[k] + h * fz;
        let mut vxs = [vx, vx + p * fx];
        let inside =
            (0.0..lx).contains(&r[0]) && (0.0..ly).contains(&r[1]) && (0.0..lz).contains(&r[2]);
        if !inside {
            finite &= r[0].is_finite() && r[1].is_finite() && r[2].is_finite();
            let old = r;
            b.wrap(&mut r, &mut vxs);
            let dv = b.wrap_velocity_change(old, r);
            vxs[0] += dv[0];
            vxs[1] += dv[0];
            vy += dv[1];
            vz += dv[2];
        }
        a.x[k] = r[0];
        a.y[k] = r[1];
        a.z[k] = r[2];
        a.vx[k] = vxs[0];
        a.vy[k] = vy;
        a.vz[k] = vz;
        if with_w {
            a.wx[k] = vxs[1];
            a.wy[k] = vy + p * fy;
            a.wz[k] = vz + p * fz;
        }
    }
    if finite {
        Ok(())
    } else {
        Err(Error::Unstable {
            what: "a bead position became non-finite",
        })
    }
}

/// Second half kick v ← v + ½Δt f(t+Δt) for slots 0..n; checks the new velocities.
pub(crate) fn kick(a: &mut Arrays<'_>, n: usize, dt: f64) -> Result<(), Error> {
    let h = 0.5 * dt;
    let mut sum = 0.0;
    for k in 0..n {
        a.vx[k] += h * a.fx[k];
        a.vy[k] += h * a.fy[k];
        a.vz[k] += h * a.fz[k];
        sum += a.vx[k] + a.vy[k] + a.vz[k];
    }
    if sum.is_finite() {
        Ok(())
    } else {
        Err(Error::Unstable {
            what: "a bead velocity became non-finite",
        })
    }
}
