//! Linear viscoelastic relaxation: the shear relaxation modulus G(t) from the
//! equilibrium stress autocorrelation (Green–Kubo), a discrete Maxwell spectrum fitted
//! to it, the dynamic moduli G′(ω), G″(ω) and their crossover, and η₀ = ∫₀^∞ G dt.
//!
//! G(t) = V/(k_BT) ⟨σ_xy(0) σ_xy(t)⟩ for an isotropic fluid; the estimate averages the
//! five independent shear components (the three off-diagonal stresses and the normal
//! stress differences N_αβ = σ_αα − σ_ββ, each of which carries 4 G):
//!
//! G(t) = V/(5k_BT) Σ_(α<β) ⟨σ_αβ(0)σ_αβ(t)⟩ + V/(30k_BT) Σ_(α<β) ⟨N_αβ(0)N_αβ(t)⟩
//!
//! (Ramírez, Sukumaran, Vorselaars & Likhtman, J. Chem. Phys. 133, 154103 (2010), eq. 13).
//! In 2D (an isotropic fluid in the x–y plane, V the area) the independent shear
//! components are σ_xy and N_xy/2 (σ_xy rotated by 45°), so
//!
//! G(t) = A/(2k_BT) [ ⟨σ_xy(0)σ_xy(t)⟩ + ⟨N_xy(0)N_xy(t)⟩/4 ].

use super::correlator::MultipleTau;
use super::dense;
use crate::error::{finite, non_negative, positive, Error};
use crate::tensor::SymMat3;

/// Stress channels correlated by [`StressAutocorrelation`]:
/// σ_xy, σ_xz, σ_yz, N_xy = σ_xx − σ_yy, N_xz = σ_xx − σ_zz, N_yz = σ_yy − σ_zz.
pub const STRESS_CHANNELS: usize = 6;

/// G from the six channel autocorrelations of [`STRESS_CHANNELS`] at one lag:
/// G = V/(k_BT) [ (C_xy + C_xz + C_yz)/5 + (C_Nxy + C_Nxz + C_Nyz)/30 ].
pub fn shear_modulus_from_channels(c: &[f64; STRESS_CHANNELS], volume: f64, kt: f64) -> f64 {
    volume / kt * ((c[0] + c[1] + c[2]) / 5.0 + (c[3] + c[4] + c[5]) / 30.0)
}

/// G from the channel autocorrelations of a 2D box (channels 0 = σ_xy and 3 = N_xy of
/// [`STRESS_CHANNELS`]): G = A/(2k_BT) [C_xy + C_Nxy/4].
pub fn shear_modulus_from_channels_2d(c: &[f64; STRESS_CHANNELS], area: f64, kt: f64) -> f64 {
    area / (2.0 * kt) * (c[0] + 0.25 * c[3])
}

/// The stress-autocorrelation estimator of G(t): a fixed-memory multiple-tau correlator
/// ([`MultipleTau`], `L` levels of `P` points) fed with the stress tensor of an
/// equilibrium box every `dt` time units.
#[derive(Debug, Clone)]
pub struct StressAutocorrelation<const L: usize, const P: usize> {
    corr: MultipleTau<STRESS_CHANNELS, L, P>,
    volume: f64,
    kt: f64,
    dt: f64,
    planar: bool,
}

impl<const L: usize, const P: usize> StressAutocorrelation<L, P> {
    /// An empty estimator for a box of volume `volume` at temperature `kt` (k_BT),
    /// sampled every `dt`; all must be finite and positive.
    pub fn new(volume: f64, kt: f64, dt: f64) -> Result<Self, Error> {
        Ok(StressAutocorrelation {
            corr: MultipleTau::new()?,
            volume: positive(volume, "volume")?,
            kt: positive(kt, "kT")?,
            dt: positive(dt, "sampling interval")?,
            planar: false,
        })
    }

    /// The estimator for a 2D box of area `area` (the module's 2D G(t)).
    pub fn new_2d(area: f64, kt: f64, dt: f64) -> Result<Self, Error> {
        let mut s = Self::new(area, kt, dt)?;
        s.planar = true;
        Ok(s)
    }

    /// The channels of [`Self::channel_points`] that are estimates of G: all six in 3D
    /// (five of them independent), σ_xy and N_xy in 2D (both independent).
    pub fn shear_channels(&self) -> &'static [usize] {
        if self.planar {
            &[0, 3]
        } else {
            &[0, 1, 2, 3, 4, 5]
        }
    }

    /// The number of independent shear components among [`Self::shear_channels`]:
    /// 5 in 3D, 2 in 2D.
    pub fn independent_channels(&self) -> usize {
        if self.planar {
            2
        } else {
            5
        }
    }

    /// Adds the stress tensor σ(t) of the next sample (non-finite input is rejected and
    /// leaves the estimator unchanged).
    pub fn push(&mut self, sigma: &SymMat3) -> Result<(), Error> {
        self.corr.push(&[
            sigma.xy,
            sigma.xz,
            sigma.yz,
            sigma.xx - sigma.yy,
            sigma.xx - sigma.zz,
            sigma.yy - sigma.zz,
        ])
    }

    /// Number of stress samples pushed.
    pub fn samples(&self) -> u64 {
        self.corr.samples()
    }

    /// Maximum number of points [`StressAutocorrelation::modulus`] can write.
    pub const fn capacity() -> usize {
        MultipleTau::<STRESS_CHANNELS, L, P>::capacity()
    }

    /// The points (t, G(t)) estimated so far, in increasing t.
    pub fn points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.corr.points().map(move |(lag, c)| {
            (
                lag as f64 * self.dt,
                if self.planar {
                    shear_modulus_from_channels_2d(&c, self.volume, self.kt)
                } else {
                    shear_modulus_from_channels(&c, self.volume, self.kt)
                },
            )
        })
    }

    /// The single-component estimates of G at each lag, in increasing t: (t, [G_xy,
    /// G_xz, G_yz, G_Nxy, G_Nxz, G_Nyz]) with G_αβ = V/(k_BT)⟨σ_αβ(0)σ_αβ(t)⟩ and
    /// G_Nαβ = V/(4k_BT)⟨N_αβ(0)N_αβ(t)⟩ (each an estimate of G for an isotropic fluid;
    /// their spread measures the noise of G; in 2D only σ_xy and N_xy are, see
    /// [`Self::shear_channels`]).
    pub fn channel_points(&self) -> impl Iterator<Item = (f64, [f64; STRESS_CHANNELS])> + '_ {
        let f = self.volume / self.kt;
        self.corr.points().map(move |(lag, c)| {
            (
                lag as f64 * self.dt,
                [
                    f * c[0],
                    f * c[1],
                    f * c[2],
                    0.25 * f * c[3],
                    0.25 * f * c[4],
                    0.25 * f * c[5],
                ],
            )
        })
    }

    /// Writes the points (t, G(t)) into `t` and `g` and returns how many were written;
    /// [`Error::BufferTooSmall`] if a slice is shorter than needed.
    pub fn modulus(&self, t: &mut [f64], g: &mut [f64]) -> Result<usize, Error> {
        let needed = self.points().count();
        let given = t.len().min(g.len());
        if given < needed {
            return Err(Error::BufferTooSmall { needed, given });
        }
        for (k, (tk, gk)) in self.points().enumerate() {
            t[k] = tk;
            g[k] = gk;
        }
        Ok(needed)
    }
}

/// η₀ = ∫ G dt by the trapezoidal rule over the points (t_i, G_i), t increasing from t₀
/// (normally 0); the Green–Kubo zero-shear viscosity when G is the stress
/// autocorrelation. Needs at least two points, finite values and increasing t.
pub fn green_kubo_viscosity(t: &[f64], g: &[f64]) -> Result<f64, Error> {
    if t.len() != g.len() || t.len() < 2 {
        return Err(Error::InvalidParameter {
            name: "t/g",
            reason: "need two or more points and slices of the same length",
        });
    }
    let mut s = 0.0;
    for i in 0..t.len() {
        finite(t[i], "time")?;
        finite(g[i], "relaxation modulus")?;
        if i > 0 {
            if t[i] <= t[i - 1] {
                return Err(Error::InvalidParameter {
                    name: "t",
                    reason: "times must increase",
                });
            }
            s += 0.5 * (g[i] + g[i - 1]) * (t[i] - t[i - 1]);
        }
    }
    Ok(s)
}

/// Largest number of modes of a [`MaxwellSpectrum`].
pub const MAX_MODES: usize = 32;

/// A discrete Maxwell (Prony) spectrum G(t) = Σ_k g_k exp(−t/τ_k), g_k ≥ 0.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct MaxwellSpectrum {
    /// Relaxation times τ_k (the first `modes` entries are used).
    pub tau: [f64; MAX_MODES],
    /// Mode strengths g_k ≥ 0.
    pub g: [f64; MAX_MODES],
    /// Number of modes in use (1 ≤ modes ≤ [`MAX_MODES`]).
    pub modes: usize,
}

/// Result of [`MaxwellSpectrum::fit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaxwellFit {
    /// The fitted spectrum.
    pub spectrum: MaxwellSpectrum,
    /// χ² = Σ [(G_i − G(t_i))/σ_i]² (σ_i = 1 unweighted).
    pub chi2: f64,
    /// Modes with non-zero weight.
    pub active_modes: usize,
}

/// A crossover of the dynamic moduli, G′(ω) = G″(ω).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Crossover {
    /// Angular frequency ω_c.
    pub omega: f64,
    /// G′(ω_c) = G″(ω_c).
    pub modulus: f64,
}

impl MaxwellSpectrum {
    /// A spectrum from given relaxation times and strengths (τ_k > 0, g_k ≥ 0, finite,
    /// at most [`MAX_MODES`] and at least one mode).
    pub fn new(tau: &[f64], g: &[f64]) -> Result<Self, Error> {
        if tau.len() != g.len() || tau.is_empty() || tau.len() > MAX_MODES {
            return Err(Error::Capacity {
                what: "Maxwell modes",
                capacity: MAX_MODES,
                requested: tau.len().max(g.len()),
            });
        }
        let mut s = MaxwellSpectrum {
            tau: [0.0; MAX_MODES],
            g: [0.0; MAX_MODES],
            modes: tau.len(),
        };
        for k in 0..tau.len() {
            s.tau[k] = positive(tau[k], "relaxation time")?;
            s.g[k] = non_negative(g[k], "mode strength")?;
        }
        Ok(s)
    }

    /// Fits non-negative strengths g_k on `modes` relaxation times log-spaced from
    /// `tau_min` to `tau_max` (τ_k = τ_min (τ_max/τ_min)^(k/(modes−1))) to the points
    /// (t_i, G_i): weighted linear least squares with g ≥ 0 by Lawson–Hanson NNLS
    /// (columns scaled to unit norm). `sigma` are the standard errors of G_i (unit
    /// weights with `None`). With one mode, τ = τ_min.
    pub fn fit(
        t: &[f64],
        g: &[f64],
        sigma: Option<&[f64]>,
        tau_min: f64,
        tau_max: f64,
        modes: usize,
    ) -> Result<MaxwellFit, Error> {
        if t.len() != g.len() || sigma.is_some_and(|s| s.len() != t.len()) || t.is_empty() {
            return Err(Error::InvalidParameter {
                name: "t/g/sigma",
                reason: "need one or more points and slices of the same length",
            });
        }
        if modes == 0 || modes > MAX_MODES {
            return Err(Error::Capacity {
                what: "Maxwell modes",
                capacity: MAX_MODES,
                requested: modes,
            });
        }
        positive(tau_min, "tau_min")?;
        positive(tau_max, "tau_max")?;
        if modes > 1 && tau_max <= tau_min {
            return Err(Error::InvalidParameter {
                name: "tau_max",
                reason: "must be > tau_min",
            });
        }
        for i in 0..t.len() {
            non_negative(t[i], "time")?;
            finite(g[i], "relaxation modulus")?;
            if let Some(s) = sigma {
                positive(s[i], "relaxation modulus standard error")?;
            }
        }
        let mut spec = MaxwellSpectrum {
            tau: [0.0; MAX_MODES],
            g: [0.0; MAX_MODES],
            modes,
        };
        for k in 0..modes {
            let f = if modes > 1 {
                k as f64 / (modes - 1) as f64
            } else {
                0.0
            };
            spec.tau[k] = tau_min * libm::pow(tau_max / tau_min, f);
        }
        // Normal equations Q = AᵀWA, c = AᵀWb with A_ik = exp(−t_i/τ_k).
        let mut q = [[0.0; MAX_MODES]; MAX_MODES];
        let mut c = [0.0; MAX_MODES];
        for i in 0..t.len() {
            let w = sigma.map_or(1.0, |s| 1.0 / (s[i] * s[i]));
            let mut row = [0.0; MAX_MODES];
            for k in 0..modes {
                row[k] = libm::exp(-t[i] / spec.tau[k]);
            }
            for k in 0..modes {
                c[k] += w * row[k] * g[i];
                for l in 0..modes {
                    q[k][l] += w * row[k] * row[l];
                }
            }
        }
        // Unit-norm columns (a mode invisible at every t keeps g = 0).
        let mut d = [0.0; MAX_MODES];
        for k in 0..modes {
            d[k] = if q[k][k] > 0.0 {
                1.0 / libm::sqrt(q[k][k])
            } else {
                0.0
            };
        }
        for k in 0..modes {
            c[k] *= d[k];
            for l in 0..modes {
                q[k][l] *= d[k] * d[l];
            }
            if d[k] == 0.0 {
                q[k][k] = 1.0;
            }
        }
        let (y, _) = dense::nnls(&q, &c, modes);
        let mut active = 0;
        for k in 0..modes {
            spec.g[k] = y[k] * d[k];
            if spec.g[k] > 0.0 {
                active += 1;
            }
        }
        let mut chi2 = 0.0;
        for i in 0..t.len() {
            let s = sigma.map_or(1.0, |s| s[i]);
            let r = (g[i] - spec.relaxation_modulus(t[i])) / s;
            chi2 += r * r;
        }
        Ok(MaxwellFit {
            spectrum: spec,
            chi2,
            active_modes: active,
        })
    }

    /// The Rouse spectrum of a chain of N ≥ 2 beads: N − 1 modes of equal strength
    /// `modulus` (νk_BT, ν the number of chains per unit volume) with the stress
    /// relaxation times of the discrete Rouse chain
    ///
    /// τ_p = τ₁ sin²(π/2N) / sin²(pπ/2N), p = 1 … N − 1,
    ///
    /// τ₁ = `tau1` the longest (Rouse, J. Chem. Phys. 21, 1272 (1953); the eigenvalues
    /// 4 sin²(pπ/2N) of the discrete chain: Doi & Edwards, *The Theory of Polymer
    /// Dynamics* (1986), §4.1). Errors: N < 2 or N − 1 > [`MAX_MODES`], τ₁ or the
    /// modulus not finite and positive.
    pub fn rouse(chain_length: usize, modulus: f64, tau1: f64) -> Result<Self, Error> {
        if chain_length < 2 || chain_length - 1 > MAX_MODES {
            return Err(Error::Capacity {
                what: "Maxwell modes",
                capacity: MAX_MODES,
                requested: chain_length.saturating_sub(1),
            });
        }
        positive(modulus, "modulus")?;
        positive(tau1, "tau1")?;
        let mut s = MaxwellSpectrum {
            tau: [0.0; MAX_MODES],
            g: [0.0; MAX_MODES],
            modes: chain_length - 1,
        };
        let n = chain_length as f64;
        let s1 = libm::sin(core::f64::consts::PI / (2.0 * n));
        for k in 0..s.modes {
            let sp = libm::sin((k + 1) as f64 * core::f64::consts::PI / (2.0 * n));
            s.tau[k] = tau1 * s1 * s1 / (sp * sp);
            s.g[k] = modulus;
        }
        Ok(s)
    }

    /// The active modes as (τ_k, g_k).
    pub fn iter(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        (0..self.modes).map(move |k| (self.tau[k], self.g[k]))
    }

    /// G(t) = Σ g_k exp(−t/τ_k).
    pub fn relaxation_modulus(&self, t: f64) -> f64 {
        self.iter().map(|(tau, g)| g * libm::exp(-t / tau)).sum()
    }

    /// Storage modulus G′(ω) = Σ g_k (ωτ_k)²/(1 + (ωτ_k)²).
    pub fn storage_modulus(&self, omega: f64) -> f64 {
        self.iter()
            .map(|(tau, g)| {
                let x = omega * tau;
                g * x * x / (1.0 + x * x)
            })
            .sum()
    }

    /// Loss modulus G″(ω) = Σ g_k ωτ_k/(1 + (ωτ_k)²).
    pub fn loss_modulus(&self, omega: f64) -> f64 {
        self.iter()
            .map(|(tau, g)| {
                let x = omega * tau;
                g * x / (1.0 + x * x)
            })
            .sum()
    }

    /// Zero-shear viscosity η₀ = ∫₀^∞ G dt = Σ g_k τ_k.
    pub fn zero_shear_viscosity(&self) -> f64 {
        self.iter().map(|(tau, g)| g * tau).sum()
    }

    /// The lowest-frequency crossover G′ = G″ where G′ rises above G″ (for one mode at
    /// ω = 1/τ). Scanned on 40 points per decade over 0.01/τ_max ≤ ω ≤ 100/τ_min of the
    /// active modes, refined by bisection in ln ω; `None` if there is none there.
    pub fn crossover(&self) -> Option<Crossover> {
        let (mut tmin, mut tmax) = (f64::INFINITY, 0.0_f64);
        for (tau, g) in self.iter() {
            if g > 0.0 {
                tmin = tmin.min(tau);
                tmax = tmax.max(tau);
            }
        }
        if tmax == 0.0 {
            return None;
        }
        let f = |lw: f64| {
            let w = libm::exp(lw);
            self.storage_modulus(w) - self.loss_modulus(w)
        };
        let (lo, hi) = (libm::log(0.01 / tmax), libm::log(100.0 / tmin));
        let steps = ((hi - lo) / core::f64::consts::LN_10 * 40.0) as usize + 1;
        let h = (hi - lo) / steps as f64;
        let mut a = lo;
        let mut fa = f(a);
        for s in 1..=steps {
            let b = lo + s as f64 * h;
            let fb = f(b);
            if fa < 0.0 && fb >= 0.0 {
                let (mut x0, mut x1) = (a, b);
                for _ in 0..100 {
                    let xm = 0.5 * (x0 + x1);
                    if f(xm) < 0.0 {
                        x0 = xm;
                    } else {
                        x1 = xm;
                    }
                }
                let omega = libm::exp(0.5 * (x0 + x1));
                return Some(Crossover {
                    omega,
                    modulus: self.storage_modulus(omega),
                });
            }
            a = b;
            fa = fb;
        }
        None
    }
}
