//! The micro melt of the LHMM drivers as the macro models see it: the Carreau–Yasuda law
//! (paper eq. 1) of the N = 8 FENE melt in the standard DPD fluid, either read from the
//! virtual rheometer's `table1.csv` (`examples/rheometer.rs`) or the measured set below.
//! Its η₀ sets the weighting α of the polymer stress (docs/design.md §9:
//! β = αη₀/(αη₀ + η_s)) and its λ the Weissenberg number Wi = 2U₀λ/L.

#![allow(dead_code)]

use std::fs;
use std::path::Path;

use lhmm::rheology::CarreauYasuda;

/// η₀, η∞, λ, a, n of the N = 8 melt (standard DPD fluid ρ = 3, a = 25, γ = 4.5,
/// Δt = 0.01; FENE K = 30, R₀ = 1.5) as measured by `cargo run --release --example
/// rheometer -- quick` (6³ Lees–Edwards boxes, 0.005 ≤ γ̇ ≤ 2; the table in that
/// driver's docs: η₀ = 3.79 ± 0.18, η∞ = 1.23 ± 0.37, λ = 2.9 ± 2.6, a = 1.61 ± 0.84,
/// n at the fit's lower bound 1e-6). Its Green–Kubo η₀ is 4.07 ± 0.17, and the
/// flow-following LHMM box gives η₀ = 4.0 ± 0.3, λ = N₁/(2η₀γ̇²) = 2.9
/// (`tests/closure_micro_dpd.rs`).
pub const MELT_N8_RHEOMETER_QUICK: [f64; 5] = [3.79, 1.23, 2.9, 1.61, 1e-6];

/// Where [`MELT_N8_RHEOMETER_QUICK`] comes from, for the drivers' output.
pub const MELT_N8_SOURCE: &str =
    "measured: `rheometer quick`, N = 8 (η₀ 3.79 ± 0.18, λ 2.9 ± 2.6; examples/rheometer.rs)";

/// The measured set [`MELT_N8_RHEOMETER_QUICK`] as a law.
pub fn melt_n8() -> CarreauYasuda {
    let [eta0, eta_inf, lambda, a, n] = MELT_N8_RHEOMETER_QUICK;
    CarreauYasuda::new(eta0, eta_inf, lambda, a, n).expect("the measured N = 8 set is valid")
}

/// The Carreau–Yasuda row of chain length `chain` in the rheometer's `table1.csv`
/// (columns `N`, `eta0`, `eta_inf`, `lambda`, `a`, `n`; and `dimension`, `model` since the
/// rheometer measures the paper's 2D melt too). With `dimension` given, a row of a melt of
/// another dimension is refused (the fit of one micro model must not parameterise
/// another). Errors name the file and what is missing.
pub fn read_cy_params(
    path: &Path,
    chain: u32,
    dimension: Option<u32>,
) -> Result<CarreauYasuda, String> {
    let text = fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| format!("{} is empty", path.display()))?
        .split(',')
        .map(str::trim)
        .collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).ok_or_else(|| {
            format!(
                "{} has no column `{name}` (expected the rheometer's table1.csv)",
                path.display()
            )
        })
    };
    let cols = [
        col("N")?,
        col("eta0")?,
        col("eta_inf")?,
        col("lambda")?,
        col("a")?,
        col("n")?,
    ];
    for line in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.get(cols[0]).and_then(|s| s.parse::<u32>().ok()) != Some(chain) {
            continue;
        }
        if let (Some(want), Some(c)) = (dimension, header.iter().position(|h| *h == "dimension")) {
            let got = f.get(c).and_then(|s| s.parse::<u32>().ok());
            if got != Some(want) {
                let model = header
                    .iter()
                    .position(|h| *h == "model")
                    .and_then(|m| f.get(m))
                    .copied()
                    .unwrap_or("?");
                return Err(format!(
                    "{}: the N = {chain} row is of the {}D model `{model}`, but this driver's micro boxes are the {want}D melt (run `rheometer -- --model standard-3d`)",
                    path.display(),
                    got.map_or("?".to_string(), |d| d.to_string())
                ));
            }
        }
        let mut v = [0.0; 5];
        for (k, &c) in cols[1..].iter().enumerate() {
            v[k] = f
                .get(c)
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "{}: the N = {chain} row has no finite `{}` (did its fit fail?)",
                        path.display(),
                        header[c]
                    )
                })?;
        }
        return CarreauYasuda::new(v[0], v[1], v[2], v[3], v[4])
            .map_err(|e| format!("{}: the N = {chain} row: {e}", path.display()));
    }
    Err(format!("{} has no row with N = {chain}", path.display()))
}
