//! The micro melt of the LHMM drivers: which DPD melt of FENE chains the micro boxes are
//! made of (`--micro`, `--chain`), its rheology as the macro models see it, the box
//! builder and the exchange schedule.
//!
//! Two micro models ([`MicroModel`]):
//! - `paper-2d` — the paper's micro model (docs/design.md §9, its Table 1): a 2D melt,
//!   n = 4, a = 25, γ = 4.5, k_BT = 1, Δt_DPD = 0.005, FENE H = 50, R₀ = 1.5
//!   (`DpdParams::PAPER_2D`, `FeneParams::PAPER`), chains of N = 8 or 16;
//! - `standard-3d` — the standard 3D DPD fluid, ρ = 3, a = 25, γ = 4.5, k_BT = 1,
//!   Δt_DPD = 0.01, FENE K = 30, R₀ = 1.5 (`DpdParams::STANDARD`, `FeneParams::DEFAULT`),
//!   chains of N = 8.
//!
//! Each material point owns one equilibrated melt in a flow-following periodic box
//! (`lhmm::dpd::flow_box`, `closure::MicroDpd::from_melt`), on the paper's exchange
//! schedule (docs/design.md §6, §9): δt = k'·Δt_DPD = M̄·Δt_SPH with the λ* = 1 mapping
//! (micro time = macro time, τ_p = α dev σ_IK block-averaged over the k' DPD steps, held
//! for M̄ SPH steps). The melt's η₀ sets α (β = αη₀/(αη₀ + η_s), eq. 3) and its λ the
//! Weissenberg number; both come from the rheometer's `table1.csv` row of the same
//! dimension and N (`examples/rheometer.rs`, [`Melt::read_cy_params`]) or from the
//! measured set of [`Melt::measured`], which names where each number comes from.

#![allow(dead_code)]

use std::fs;
use std::path::Path;

use lhmm::closure::MicroDpd;
use lhmm::coupling::{Exchange, UnitsMapping};
use lhmm::dpd::{
    build_melt, melt_capacity, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage,
    MeltSpec,
};
use lhmm::rheology::CarreauYasuda;

/// The DPD model of the micro boxes (`--micro`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MicroModel {
    /// The paper's 2D melt (module docs).
    Paper2d,
    /// The standard 3D DPD fluid (module docs).
    Standard3d,
}

impl MicroModel {
    /// `paper-2d` or `standard-3d` (the names of the rheometer's `--model` and of its
    /// `table1.csv` column `model`).
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "paper-2d" => Ok(MicroModel::Paper2d),
            "standard-3d" => Ok(MicroModel::Standard3d),
            _ => Err(format!("`{s}`: expected paper-2d or standard-3d")),
        }
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            MicroModel::Paper2d => "paper-2d",
            MicroModel::Standard3d => "standard-3d",
        }
    }

    /// Spatial dimension of the boxes.
    pub fn dimension(self) -> u32 {
        match self {
            MicroModel::Paper2d => 2,
            MicroModel::Standard3d => 3,
        }
    }

    /// The DPD fluid.
    pub fn params(self) -> DpdParams {
        match self {
            MicroModel::Paper2d => DpdParams::PAPER_2D,
            MicroModel::Standard3d => DpdParams::STANDARD,
        }
    }

    /// The FENE bonds.
    pub fn fene(self) -> FeneParams {
        match self {
            MicroModel::Paper2d => FeneParams::PAPER,
            MicroModel::Standard3d => FeneParams::DEFAULT,
        }
    }

    /// The chain lengths of the drivers' boxes (a measured set, [`Melt::measured`], or a
    /// `table1.csv` row is needed for each).
    pub fn chains(self) -> &'static [usize] {
        match self {
            MicroModel::Paper2d => &[8, 16],
            MicroModel::Standard3d => &[8],
        }
    }
}

/// The measured rheology of a melt, in its own DPD units (the macro units under λ* = 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    /// Zero-shear viscosity η₀ (sets α) and its standard error.
    pub eta0: (f64, f64),
    /// Relaxation time λ (sets the Weissenberg number).
    pub lambda: f64,
    /// The Carreau–Yasuda law (η₀, η∞, λ, a, n), where the rheometer resolved one.
    pub cy: Option<[f64; 5]>,
    /// Where the numbers come from.
    pub source: &'static str,
}

impl Measured {
    /// The Carreau–Yasuda law: the measured one, else the Newtonian law at η₀
    /// (η∞ = 0, a = 1, n = 1: no thinning was resolved, so none is assumed).
    pub fn law(&self) -> CarreauYasuda {
        let [eta0, eta_inf, lambda, a, n] =
            self.cy.unwrap_or([self.eta0.0, 0.0, self.lambda, 1.0, 1.0]);
        CarreauYasuda::new(eta0, eta_inf, lambda, a, n).expect("the measured sets are valid")
    }
}

/// A micro melt: the model and the chain length N.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Melt {
    /// The DPD model.
    pub model: MicroModel,
    /// Beads per chain N.
    pub chain: usize,
}

/// The micro boxes of the drivers before the 2D model: the 3D N = 8 melt.
pub const STANDARD_3D_N8: Melt = Melt {
    model: MicroModel::Standard3d,
    chain: 8,
};

/// Beads per chain of the 3D melt ([`STANDARD_3D_N8`]).
pub const CHAIN: usize = 8;

/// η₀ of the 3D N = 8 melt: the flow-following LHMM box of 10 × 10 × 3 r_c³ at a low rate
/// (`tests/closure_micro_dpd.rs`, 4.0 ± 0.3); the rheometer's Green–Kubo integral gives
/// 4.07 ± 0.17, its Carreau–Yasuda fit 3.79 ± 0.18 (`rheometer quick --model standard-3d`).
pub const ETA0_MEASURED: f64 = 4.0;

/// λ = N₁/(2η₀γ̇²) of the 3D N = 8 melt at γ̇ = 0.1 (`tests/closure_micro_dpd.rs`); the
/// rheometer's Carreau–Yasuda λ is 2.9 ± 2.6.
pub const LAMBDA_MEASURED: f64 = 2.9;

impl Melt {
    /// The melt of `model` with chains of `chain` beads; a one-line error for a chain
    /// length the drivers do not offer ([`MicroModel::chains`]).
    pub fn new(model: MicroModel, chain: usize) -> Result<Self, String> {
        if !model.chains().contains(&chain) {
            return Err(format!(
                "--chain {chain}: the {} micro model offers N = {:?}",
                model.name(),
                model.chains()
            ));
        }
        Ok(Melt { model, chain })
    }

    /// The measured set of this melt, or a one-line error where there is none (then the
    /// `table1.csv` row is needed, `--cy-params`).
    ///
    /// - standard-3d, N = 8: the Carreau–Yasuda fit of `rheometer quick --model
    ///   standard-3d` (6³ Lees–Edwards boxes, 0.005 ≤ γ̇ ≤ 2: η₀ = 3.79 ± 0.18,
    ///   η∞ = 1.23 ± 0.37, λ = 2.9 ± 2.6, a = 1.61 ± 0.84, n at the bound 1e-6), and
    ///   η₀ = [`ETA0_MEASURED`], λ = [`LAMBDA_MEASURED`] of the LHMM box itself;
    /// - paper-2d, N = 8: η₀ = 11.58 ± 0.24 (Green–Kubo) and λ = τ_w = 4.4 (the terminal
    ///   time Σgτ²/Σgτ of the Maxwell spectrum) of `rheometer quick --chains 4,8`
    ///   (README.md, "The paper's 2D micro model"); its Carreau–Yasuda fit resolves only
    ///   η₀ (11.9), so no law;
    /// - paper-2d, N = 16: η₀ = 27.81 ± 3.52 (Green–Kubo: the running integral of G to
    ///   twice its plateau onset, `lhmm::rheology::green_kubo`) and λ = τ_w = 54.5 (the
    ///   terminal time of the Maxwell spectrum fitted to G(t)) of three runs
    ///   `rheometer quick --chains 16 --no-sweep --seed 1000|2000|3000` (12 replicas ×
    ///   3000 time units, docs/table1.md); its Carreau–Yasuda fit (run B of
    ///   docs/table1.md) resolves no parameter, so no law.
    pub fn measured(&self) -> Result<Measured, String> {
        match (self.model, self.chain) {
            (MicroModel::Standard3d, 8) => Ok(Measured {
                eta0: (ETA0_MEASURED, 0.3),
                lambda: LAMBDA_MEASURED,
                cy: Some([3.79, 1.23, 2.9, 1.61, 1e-6]),
                source: "measured: the 3D N = 8 melt, CY fit of `rheometer quick --model standard-3d` (η₀ 3.79 ± 0.18, λ 2.9 ± 2.6), LHMM box η₀ 4.0 ± 0.3 (tests/closure_micro_dpd.rs)",
            }),
            (MicroModel::Paper2d, 8) => Ok(Measured {
                eta0: (11.58, 0.24),
                lambda: 4.4,
                cy: None,
                source: "measured: the 2D N = 8 melt, `rheometer quick --chains 4,8` (Green–Kubo η₀ 11.58 ± 0.24, λ = τ_w 4.4; no CY law resolved: Newtonian at η₀)",
            }),
            (MicroModel::Paper2d, 16) => Ok(Measured {
                eta0: (27.81, 3.52),
                lambda: 54.5,
                cy: None,
                source: "measured: the 2D N = 16 melt, `rheometer quick --chains 16 --no-sweep --seed 1000|2000|3000` (12 replicas × 3000 t.u.; Green–Kubo η₀ 27.81 ± 3.52 to twice the plateau onset, λ = τ_w 54.5; no CY law resolved: Newtonian at η₀)",
            }),
            _ => Err(format!(
                "no measured set for the {} melt: give --cy-params (the table1.csv of `rheometer -- quick --model {} --chains {}`)",
                self.label(),
                self.model.name(),
                self.chain
            )),
        }
    }

    /// "paper-2d N = 8" etc.
    pub fn label(&self) -> String {
        format!("{} N = {}", self.model.name(), self.chain)
    }

    /// Δt_DPD of the boxes.
    pub fn dt(&self) -> f64 {
        self.model.params().dt
    }

    /// The box edges of this model for a preset's 3D edges: the edges themselves in 3D;
    /// in 2D the square of the same bead count, side √(ρ₃ L_x L_y L_z / ρ₂) (8 × 8 × 3 →
    /// 12², 576 beads; 5 × 5 × 3 → 7.5², 224; 28 × 28 × 10 → 76.7², the paper's 76).
    pub fn edges_for(&self, edges_3d: [f64; 3]) -> [f64; 3] {
        match self.model {
            MicroModel::Standard3d => edges_3d,
            MicroModel::Paper2d => {
                let v = edges_3d[0] * edges_3d[1] * edges_3d[2];
                let side = (DpdParams::STANDARD.density * v / DpdParams::PAPER_2D.density).sqrt();
                [side, side, 1.0]
            }
        }
    }

    /// The periodic box of `edges` (x, y in 2D).
    pub fn boundary(&self, edges: [f64; 3]) -> Result<Boundary, lhmm::Error> {
        Boundary::with_dimension(
            self.model.dimension() as usize,
            edges,
            BoundaryKind::Periodic,
        )
    }

    /// Beads per box of `edges`: ⌊ρV/N⌋·N.
    pub fn beads(&self, edges: [f64; 3]) -> Result<usize, lhmm::Error> {
        melt_capacity(
            self.model.params().density,
            &self.boundary(edges)?,
            self.chain,
        )
    }

    /// An equilibrated melt in a plainly periodic box of `edges`.
    pub fn melt_box(
        &self,
        edges: [f64; 3],
        equilibration_steps: u64,
        seed: u64,
    ) -> Result<DpdBox<HeapStorage>, lhmm::Error> {
        let b = self.boundary(edges)?;
        let mut spec = MeltSpec::new(self.chain, seed);
        spec.equilibration_steps = equilibration_steps;
        let cap = melt_capacity(self.model.params().density, &b, self.chain)?;
        build_melt(
            HeapStorage::new(cap),
            self.model.params(),
            self.model.fene(),
            b,
            &spec,
        )
    }

    /// The closure of one material point: the melt in a flow-following periodic box, with
    /// the identity mapping (the coupled solver maps every closure itself,
    /// `coupling::Lhmm`).
    pub fn closure(
        &self,
        edges: [f64; 3],
        equilibration_steps: u64,
        seed: u64,
    ) -> Result<MicroDpd<HeapStorage>, lhmm::Error> {
        MicroDpd::from_melt(
            self.melt_box(edges, equilibration_steps, seed)?,
            UnitsMapping::IDENTITY,
        )
    }

    /// A 2D box must hold its chains: both edges ≥ 2 R_ee, with R_ee = √⟨R_ee²⟩ of an
    /// equilibrated box (seed `seed`); returns R_ee, or a one-line error. 3D boxes are
    /// not checked (their z edge is below 2 R_ee by design, docs/design.md §9 reduced).
    pub fn check_box(
        &self,
        edges: [f64; 3],
        equilibration_steps: u64,
        seed: u64,
    ) -> Result<f64, String> {
        let b = self
            .melt_box(edges, equilibration_steps, seed)
            .map_err(|e| format!("micro box {edges:?}: {e}"))?;
        let ree = b.chain_stats().ree2.sqrt();
        if self.model == MicroModel::Paper2d && edges[0].min(edges[1]) < 2.0 * ree {
            return Err(format!(
                "micro box {} × {}: below 2 R_ee = {:.2} of the {} chains",
                edges[0],
                edges[1],
                2.0 * ree,
                self.label()
            ));
        }
        Ok(ree)
    }

    /// The paper's schedule under λ* = 1 (`UnitsMapping::paper(α)`): δt = k'·Δt_DPD, split
    /// into the fewest M̄ SPH steps of at most `dt_max` each (Δt_SPH = δt/M̄).
    pub fn exchange(&self, k_prime: u64, dt_max: f64) -> Result<Exchange, lhmm::Error> {
        let interval = k_prime as f64 * self.dt();
        if !(dt_max.is_finite() && dt_max > 0.0) {
            return Err(lhmm::Error::InvalidParameter {
                name: "dt_max",
                reason: "the largest SPH step must be finite and > 0",
            });
        }
        let m_bar = (interval / dt_max * (1.0 - 1e-12)).ceil().max(1.0) as usize;
        Exchange::new(interval / m_bar as f64, m_bar)
    }

    /// The Carreau–Yasuda row of this melt in the rheometer's `table1.csv` (columns `N`,
    /// `eta0`, `eta_inf`, `lambda`, `a`, `n`, and `dimension`, `model`): the row of chain
    /// length N; a row of another dimension is refused (the fit of one micro model must
    /// not parameterise another), as is a table without the `dimension` column for a 2D
    /// melt (an old table is of the 3D model). Errors name the file and what is missing.
    pub fn read_cy_params(&self, path: &Path) -> Result<CarreauYasuda, String> {
        read_cy_params(path, self.chain as u32, Some(self.model.dimension()))
    }
}

/// The measured 3D N = 8 set as a law (`Melt::measured`).
pub fn melt_n8() -> CarreauYasuda {
    STANDARD_3D_N8
        .measured()
        .expect("the 3D N = 8 set exists")
        .law()
}

/// The size of the micro boxes and how they are prepared.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MicroBoxSpec {
    /// Box edges (r_c) of the 3D model; x–y is the flow plane, z ≥ 3 r_c (the cell grid's
    /// minimum). The 2D model's are [`Melt::edges_for`] these.
    pub edge: [f64; 3],
    /// DPD steps of equilibration after the chains are laid down (a few Rouse times).
    pub equilibration_steps: u64,
    /// Seed of point k is `seed + k`.
    pub seed: u64,
}

impl MicroBoxSpec {
    /// Beads per box of the 3D N = 8 melt.
    pub fn beads(&self) -> usize {
        STANDARD_3D_N8.beads(self.edge).unwrap_or(0)
    }

    /// The closure of material point `k`, of the 3D N = 8 melt.
    pub fn build(&self, k: usize) -> Result<MicroDpd<HeapStorage>, lhmm::Error> {
        self.build_of(&STANDARD_3D_N8, k)
    }

    /// The closure of material point `k`, of `melt` (edges [`Melt::edges_for`]).
    pub fn build_of(&self, melt: &Melt, k: usize) -> Result<MicroDpd<HeapStorage>, lhmm::Error> {
        melt.closure(
            melt.edges_for(self.edge),
            self.equilibration_steps,
            self.seed + k as u64,
        )
    }
}

/// The 3D schedule (`Melt::exchange` of [`STANDARD_3D_N8`]).
pub fn exchange(k_prime: u64, dt_max: f64) -> Result<Exchange, lhmm::Error> {
    STANDARD_3D_N8.exchange(k_prime, dt_max)
}

/// The Carreau–Yasuda row of chain length `chain` in the rheometer's `table1.csv`
/// (columns `N`, `eta0`, `eta_inf`, `lambda`, `a`, `n`; and `dimension`, `model`). With
/// `dimension` given, a row of a melt of another dimension is refused, and so is a 2D
/// request on a table without the `dimension` column (written before the rheometer
/// measured 2D melts: its rows are 3D). Errors name the file and what is missing.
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
    let dim_col = header.iter().position(|h| *h == "dimension");
    if dimension == Some(2) && dim_col.is_none() {
        return Err(format!(
            "{} has no column `dimension`: its rows are of the 3D model, but the micro boxes are the 2D melt (run `rheometer -- --model paper-2d`)",
            path.display()
        ));
    }
    for line in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.get(cols[0]).and_then(|s| s.parse::<u32>().ok()) != Some(chain) {
            continue;
        }
        if let (Some(want), Some(c)) = (dimension, dim_col) {
            let got = f.get(c).and_then(|s| s.parse::<u32>().ok());
            if got != Some(want) {
                let model = header
                    .iter()
                    .position(|h| *h == "model")
                    .and_then(|m| f.get(m))
                    .copied()
                    .unwrap_or("?");
                let wanted = if want == 2 { "paper-2d" } else { "standard-3d" };
                return Err(format!(
                    "{}: the N = {chain} row is of the {}D model `{model}`, but the micro boxes are the {want}D melt (run `rheometer -- --model {wanted}`)",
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
