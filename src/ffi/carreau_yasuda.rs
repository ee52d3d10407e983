//! C ABI of the Carreau–Yasuda model (paper eq. 1, [`crate::rheology::carreau_yasuda`]):
//! η(γ̇) = η∞ + (η₀ − η∞) [1 + (λγ̇)^a]^((n−1)/a).

use super::{check_elems, guard, lhmm_status, non_null};
use crate::rheology::CarreauYasuda;

/// Carreau–Yasuda parameters (eq. 1): η₀ > η∞ ≥ 0, λ > 0, a > 0, 0 < n ≤ 1.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_camel_case_types)]
pub struct lhmm_carreau_yasuda {
    /// Zero-shear viscosity η₀.
    pub eta0: f64,
    /// Infinite-shear viscosity η∞.
    pub eta_inf: f64,
    /// Time constant λ (Wi = λγ̇).
    pub lambda: f64,
    /// Transition sharpness a.
    pub a: f64,
    /// Power-law index n.
    pub n: f64,
}

impl lhmm_carreau_yasuda {
    /// The validated core model.
    pub(crate) fn to_model(self) -> Result<CarreauYasuda, crate::Error> {
        CarreauYasuda::new(self.eta0, self.eta_inf, self.lambda, self.a, self.n)
    }
}

impl From<CarreauYasuda> for lhmm_carreau_yasuda {
    fn from(m: CarreauYasuda) -> Self {
        lhmm_carreau_yasuda {
            eta0: m.eta0,
            eta_inf: m.eta_inf,
            lambda: m.lambda,
            a: m.a,
            n: m.n,
        }
    }
}

/// Checks the parameter ranges of eq. 1: `LHMM_STATUS_OK`, `NULL_ARGUMENT`,
/// `NON_FINITE` or `INVALID_ARGUMENT`.
///
/// # Safety
/// `params` is NULL or points to a readable `lhmm_carreau_yasuda`.
#[no_mangle]
pub unsafe extern "C" fn lhmm_carreau_yasuda_validate(
    params: *const lhmm_carreau_yasuda,
) -> lhmm_status {
    guard(|| {
        non_null(params)?;
        // SAFETY: non-NULL and readable by the contract; the struct is plain f64s.
        let p = unsafe { *params };
        p.to_model()?;
        Ok(())
    })
}

/// The viscosities η(γ̇_k) of eq. 1 at `n` shear rates: `eta_out[k] = η(shear_rates[k])`.
/// Every rate must be finite (`NON_FINITE`) and ≥ 0 (`INVALID_ARGUMENT`); all inputs are
/// checked before `eta_out` is written. `n = 0` is a no-op (pointers still checked).
///
/// # Safety
/// `params` is NULL or readable; `shear_rates` and `eta_out` are NULL or valid for `n`
/// doubles (reads, resp. writes) and do not overlap.
#[no_mangle]
pub unsafe extern "C" fn lhmm_carreau_yasuda_viscosity(
    params: *const lhmm_carreau_yasuda,
    shear_rates: *const f64,
    n: usize,
    eta_out: *mut f64,
) -> lhmm_status {
    guard(|| {
        non_null(params)?;
        non_null(shear_rates)?;
        non_null(eta_out)?;
        check_elems(n)?;
        // SAFETY: non-NULL and readable by the contract.
        let model = unsafe { *params }.to_model()?;
        // SAFETY: valid for n doubles by the contract, n·8 ≤ isize::MAX checked above.
        let rates = unsafe { core::slice::from_raw_parts(shear_rates, n) };
        for &g in rates {
            model.viscosity(g)?;
        }
        // SAFETY: valid for n writes by the contract and not overlapping `rates`.
        let out = unsafe { core::slice::from_raw_parts_mut(eta_out, n) };
        for (o, &g) in out.iter_mut().zip(rates) {
            *o = model.viscosity_unchecked(g);
        }
        Ok(())
    })
}
