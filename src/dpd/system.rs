//! The DPD box: beads in a fixed-capacity SoA [`Storage`], their bonds, the boundary,
//! and the time step (docs/design.md §3).

use super::boundary::Boundary;
use super::cells::{CellGrid, NoVirial, PairBackend, VirialSink};
use super::forces::{DpdPair, FeneBond};
use super::integrator;
use super::params::{DpdParams, FeneParams};
use super::soa::{arrays_mut, arrays_ref, Arrays, ArraysRef, Storage, NONE};
use super::stress::TotalVirial;
use crate::error::{finite, Error};
use crate::tensor::SymMat3;

/// An extra force on each bead, evaluated once per step after the pair and bond forces
/// at the new positions and predicted velocities ṽ (body forces, the ABC buffer's
/// friction and noise, walls). Closures `FnMut(id, r, ṽ) -> F` implement it. In a 2D
/// box the z component is discarded.
pub trait ExternalForce {
    /// The force on bead `id` at position `r` with predicted velocity `v`.
    fn force(&mut self, id: u32, r: [f64; 3], v: [f64; 3]) -> [f64; 3];
    /// `false` if the force is identically zero (the loop over beads is skipped).
    fn is_active(&self) -> bool {
        true
    }
    /// `Some((δ, c))` if the force is the in-plane linear field F = δ (x − c_x, y − c_y, 0)
    /// on every bead: the force loop then runs as one pass over the x and y arrays,
    /// with the bits of [`Self::force`] (which must give the same field). Default `None`.
    fn in_plane_linear(&self) -> Option<(f64, [f64; 2])> {
        None
    }
}

impl<F: FnMut(u32, [f64; 3], [f64; 3]) -> [f64; 3]> ExternalForce for F {
    #[inline]
    fn force(&mut self, id: u32, r: [f64; 3], v: [f64; 3]) -> [f64; 3] {
        self(id, r, v)
    }
}

/// The largest bead capacity of a box, 2²⁷ − 1 (the pair loop tags slots with 27 bits);
/// larger storages are used up to this many beads.
pub const MAX_BEADS: usize = (1 << 27) - 1;

/// No external force.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoExternal;

impl ExternalForce for NoExternal {
    #[inline(always)]
    fn force(&mut self, _: u32, _: [f64; 3], _: [f64; 3]) -> [f64; 3] {
        [0.0; 3]
    }
    fn is_active(&self) -> bool {
        false
    }
}

/// A DPD box of beads and FENE-bonded linear chains.
///
/// Beads have stable *ids* 0..len() in the order they were added; their storage *slots*
/// are re-sorted into cell order every step ([`Self::slot_of`], [`Self::ids`] map between
/// them). Chains are runs of consecutive ids joined by FENE bonds, added by
/// [`Self::add_chain`]. Mass m = 1.
///
/// ```
/// use lhmm::dpd::{Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage};
/// let b = Boundary::new([4.0; 3], BoundaryKind::Periodic)?;
/// let mut bx = DpdBox::new(HeapStorage::new(200), DpdParams::STANDARD, FeneParams::DEFAULT, b, 1)?;
/// bx.add_bead([1.0, 2.0, 3.0], [0.0; 3])?;
/// bx.add_chain(&[[1.0, 1.0, 1.0], [1.5, 1.0, 1.0]], None)?;
/// bx.step()?;
/// # Ok::<(), lhmm::Error>(())
/// ```
///
/// A box with clonable storage (e.g. `HeapStorage`) clones into an identical box that
/// continues bitwise identically; [`Self::set_seed`] then makes it an independent replica.
#[derive(Clone)]
pub struct DpdBox<S: Storage> {
    storage: S,
    cap: usize,
    n: usize,
    params: DpdParams,
    fene: FeneParams,
    boundary: Boundary,
    grid: CellGrid,
    seed: u64,
    step: u64,
    time: f64,
    forces_valid: bool,
    virial: TotalVirial,
    random_virial: bool,
    n_bonds: usize,
    n_chains: usize,
}

impl<S: Storage> DpdBox<S> {
    /// An empty box working in `storage` (capacity = what the storage holds, at most
    /// [`MAX_BEADS`], and ≥ 28 so that 3×3×3 cells fit). Errors on invalid parameters, an
    /// edge below 3 r_c, or too little storage for the cells.
    pub fn new(
        storage: S,
        params: DpdParams,
        fene: FeneParams,
        boundary: Boundary,
        seed: u64,
    ) -> Result<Self, Error> {
        params.validate()?;
        fene.validate()?;
        let cap = storage.capacity().min(MAX_BEADS);
        if cap < 28 {
            return Err(Error::Capacity {
                what: "bead storage (at least 28 beads)",
                capacity: cap,
                requested: 28,
            });
        }
        let grid = CellGrid::for_boundary(&boundary, params.rc, cap - 1)?;
        Ok(DpdBox {
            storage,
            cap,
            n: 0,
            params,
            fene,
            boundary,
            grid,
            seed,
            step: 0,
            time: 0.0,
            forces_valid: false,
            virial: TotalVirial::default(),
            random_virial: true,
            n_bonds: 0,
            n_chains: 0,
        })
    }

    #[inline]
    fn arrays(&mut self) -> Arrays<'_> {
        let cap = self.cap;
        split(&mut self.storage, cap)
    }

    #[inline]
    pub(crate) fn arrays_ref(&self) -> ArraysRef<'_> {
        arrays_ref(self.storage.reals(), self.storage.ints(), self.cap, self.n)
    }

    /// Number of beads.
    #[inline]
    pub fn len(&self) -> usize {
        self.n
    }

    /// `true` if the box has no beads.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Bead capacity.
    #[inline]
    pub fn capacity(&self) -> usize {
        self.cap
    }

    /// Pair and integrator parameters.
    #[inline]
    pub fn params(&self) -> &DpdParams {
        &self.params
    }

    /// FENE parameters.
    #[inline]
    pub fn fene(&self) -> &FeneParams {
        &self.fene
    }

    /// The boundary (lengths, kind, Lees–Edwards offset).
    #[inline]
    pub fn boundary(&self) -> &Boundary {
        &self.boundary
    }

    /// Changes the boundary kind (e.g. starts Lees–Edwards shear, or changes its rate).
    pub fn set_boundary_kind(&mut self, kind: super::boundary::BoundaryKind) -> Result<(), Error> {
        self.boundary.set_kind(kind)?;
        self.forces_valid = false;
        Ok(())
    }

    /// Opens or closes faces (see [`Boundary::set_open`]).
    pub fn set_open_faces(&mut self, open: [bool; 3]) -> Result<(), Error> {
        self.boundary.set_open(open)?;
        self.forces_valid = false;
        Ok(())
    }

    /// The cell grid.
    #[inline]
    pub fn cells(&self) -> &CellGrid {
        &self.grid
    }

    /// Runs the pair loop of this box on `backend` (see [`CellGrid::set_pair_backend`]:
    /// every backend gives the same bits). Errors if the CPU or build does not support it.
    pub fn set_pair_backend(&mut self, backend: PairBackend) -> Result<(), Error> {
        self.grid.set_pair_backend(backend)
    }

    /// With `include` false the total virial (and so [`Self::stress`]) leaves out the
    /// pair random force, σ w θ_ij/√Δt ê: zero-mean and white (θ_ij is drawn afresh each
    /// step, independent of the positions), so stress *averages* stay unbiased and lose
    /// that noise ([`DpdPair::with_random_virial`], docs/design.md §6). The forces and the
    /// trajectory do not change. An instantaneous stress without it is not the
    /// Irving–Kirkwood stress of the step: keep the default (included) wherever the
    /// fluctuations themselves are used (Green–Kubo correlations). A setting of the box,
    /// not part of its saved state; applies from the next force evaluation.
    #[inline]
    pub fn set_random_virial(&mut self, include: bool) {
        self.random_virial = include;
    }

    /// Whether the total virial includes the pair random force ([`Self::set_random_virial`]).
    #[inline]
    pub fn random_virial(&self) -> bool {
        self.random_virial
    }

    /// Volume V (in 2D the area).
    #[inline]
    pub fn volume(&self) -> f64 {
        self.boundary.volume()
    }

    /// The spatial dimension d of the box (2 or 3, that of its [`Boundary`]).
    #[inline]
    pub fn dimension(&self) -> usize {
        self.boundary.dimension()
    }

    /// The seed of the pair noise.
    #[inline]
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Re-keys the pair noise of the following steps on `seed` (e.g. for independent
    /// replicas of one equilibrated box).
    pub fn set_seed(&mut self, seed: u64) {
        self.seed = seed;
    }

    /// Steps taken.
    #[inline]
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Simulated time.
    #[inline]
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Restores the clock (step count and time), e.g. from a checkpoint. The pair noise
    /// of the next step is keyed on `step + 1`.
    pub fn set_clock(&mut self, step: u64, time: f64) -> Result<(), Error> {
        finite(time, "time")?;
        self.step = step;
        self.time = time;
        Ok(())
    }

    /// Number of FENE bonds.
    #[inline]
    pub fn n_bonds(&self) -> usize {
        self.n_bonds
    }

    /// Number of chains added by [`Self::add_chain`].
    #[inline]
    pub fn n_chains(&self) -> usize {
        self.n_chains
    }

    /// Adds a free bead; returns its id. Errors (state unchanged) on a non-finite input
    /// or a full box. Positions are wrapped into the box.
    pub fn add_bead(&mut self, r: [f64; 3], v: [f64; 3]) -> Result<u32, Error> {
        self.check_room(1)?;
        check_vec(r, "bead position")?;
        check_vec(v, "bead velocity")?;
        let id = self.n as u32;
        self.push(r, v, NONE, id);
        Ok(id)
    }

    /// Adds a linear chain of FENE-bonded beads at `positions` (consecutive beads bonded;
    /// positions may be unwrapped), with `velocities` (zero if `None`); returns the id of
    /// its first bead (its beads have ids first..first+len). Errors, leaving the box
    /// unchanged, on non-finite input, a full box, a length mismatch, or a bond at or
    /// beyond R₀ ([`Error::BondOverstretched`]).
    pub fn add_chain(
        &mut self,
        positions: &[[f64; 3]],
        velocities: Option<&[[f64; 3]]>,
    ) -> Result<u32, Error> {
        let m = positions.len();
        if m == 0 {
            return Err(Error::InvalidParameter {
                name: "positions",
                reason: "a chain needs at least one bead",
            });
        }
        self.check_room(m)?;
        if let Some(v) = velocities {
            if v.len() != m {
                return Err(Error::InvalidParameter {
                    name: "velocities",
                    reason: "must have one entry per bead",
                });
            }
            for &vk in v {
                check_vec(vk, "bead velocity")?;
            }
        }
        let first = self.n as u32;
        for (k, &r) in positions.iter().enumerate() {
            check_vec(r, "bead position")?;
            if k > 0 {
                let p = positions[k - 1];
                let (d, _) = self
                    .boundary
                    .minimum_image([r[0] - p[0], r[1] - p[1], r[2] - p[2]]);
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                FeneBond::new(&self.fene).scale(r2, first + k as u32 - 1, first + k as u32)?;
            }
        }
        for (k, &r) in positions.iter().enumerate() {
            let v = velocities.map_or([0.0; 3], |v| v[k]);
            let id = first + k as u32;
            let next = if k + 1 < m { id + 1 } else { NONE };
            self.push(r, v, next, first);
        }
        self.n_bonds += m - 1;
        self.n_chains += 1;
        Ok(first)
    }

    /// Appends one bead of a chain being laid down by a builder that has checked the
    /// capacity and the bond lengths (internal).
    pub(crate) fn push_chain_bead(&mut self, r: [f64; 3], first: bool, last: bool) {
        let id = self.n as u32;
        let head = if first {
            id
        } else {
            self.arrays_ref().head[id as usize - 1]
        };
        self.push(r, [0.0; 3], if last { NONE } else { id + 1 }, head);
        if !first {
            self.n_bonds += 1;
        }
        if first && !last {
            self.n_chains += 1;
        }
    }

    fn check_room(&self, m: usize) -> Result<(), Error> {
        if self.n + m > self.cap {
            Err(Error::Capacity {
                what: "DPD box beads",
                capacity: self.cap,
                requested: self.n + m,
            })
        } else {
            Ok(())
        }
    }

    fn push(&mut self, r: [f64; 3], v: [f64; 3], next: u32, head: u32) {
        let k = self.n;
        let b = self.boundary;
        let mut r = r;
        let mut vx = [v[0]];
        let old = r;
        b.wrap(&mut r, &mut vx);
        let dv = b.wrap_velocity_change(old, r);
        let a = &mut self.arrays();
        a.x[k] = r[0];
        a.y[k] = r[1];
        a.z[k] = r[2];
        a.vx[k] = vx[0] + dv[0];
        a.vy[k] = v[1] + dv[1];
        a.vz[k] = v[2] + dv[2];
        a.fx[k] = 0.0;
        a.fy[k] = 0.0;
        a.fz[k] = 0.0;
        a.id[k] = k as u32;
        a.slot[k] = k as u32;
        a.next[k] = next;
        a.head[k] = head;
        self.n += 1;
        self.forces_valid = false;
    }

    /// Positions (x, y, z) by slot.
    pub fn positions(&self) -> [&[f64]; 3] {
        let a = self.arrays_ref();
        [a.x, a.y, a.z]
    }

    /// Velocities (v_x, v_y, v_z) by slot (at the end of the last step).
    pub fn velocities(&self) -> [&[f64]; 3] {
        let a = self.arrays_ref();
        [a.vx, a.vy, a.vz]
    }

    /// Forces (f_x, f_y, f_z) by slot, of the last force evaluation.
    pub fn forces(&self) -> [&[f64]; 3] {
        let a = self.arrays_ref();
        [a.fx, a.fy, a.fz]
    }

    /// The id of each slot.
    pub fn ids(&self) -> &[u32] {
        self.arrays_ref().id
    }

    /// The slot of bead `id` (`None` if out of range).
    #[inline]
    pub fn slot_of(&self, id: u32) -> Option<usize> {
        ((id as usize) < self.n).then(|| self.arrays_ref().slot[id as usize] as usize)
    }

    /// The bonded successor of bead `id` in its chain, if any.
    #[inline]
    pub fn bond_partner(&self, id: u32) -> Option<u32> {
        if (id as usize) < self.n {
            let j = self.arrays_ref().next[id as usize];
            (j != NONE).then_some(j)
        } else {
            None
        }
    }

    /// The first bead (chain head id) of the chain of bead `id` (itself for a free bead).
    #[inline]
    pub fn chain_head(&self, id: u32) -> Option<u32> {
        ((id as usize) < self.n).then(|| self.arrays_ref().head[id as usize])
    }

    /// Position and velocity of bead `id`.
    pub fn bead(&self, id: u32) -> Option<([f64; 3], [f64; 3])> {
        let k = self.slot_of(id)?;
        let a = self.arrays_ref();
        Some(([a.x[k], a.y[k], a.z[k]], [a.vx[k], a.vy[k], a.vz[k]]))
    }

    /// Mutable positions and velocities by slot, for boundary treatments and set-up
    /// (e.g. the ABC buffer's velocity resets): `f(x, y, z, vx, vy, vz, ids)`. The stored
    /// forces stay as they are — call [`Self::invalidate_forces`] after large changes so
    /// that the next step starts from recomputed forces. Positions may leave the box;
    /// the next step wraps them (across open faces they stay where they are).
    pub fn with_beads_mut<R>(
        &mut self,
        f: impl FnOnce([&mut [f64]; 3], [&mut [f64]; 3], &[u32]) -> R,
    ) -> R {
        let n = self.n;
        let a = self.arrays();
        f(
            [&mut a.x[..n], &mut a.y[..n], &mut a.z[..n]],
            [&mut a.vx[..n], &mut a.vy[..n], &mut a.vz[..n]],
            &a.id[..n],
        )
    }

    /// Makes the next step recompute the forces at the current state before moving.
    pub fn invalidate_forces(&mut self) {
        self.forces_valid = false;
    }

    /// Translates the whole chain of bead `id` by `dr` and adds `dv` to its velocities
    /// (re-insertion of chains by boundary treatments; bonds are unchanged since all
    /// beads move together). The beads are wrapped at the next step. Errors on a
    /// non-finite input or an unknown id.
    pub fn translate_chain(&mut self, id: u32, dr: [f64; 3], dv: [f64; 3]) -> Result<(), Error> {
        check_vec(dr, "translation")?;
        check_vec(dv, "velocity change")?;
        let head = self.chain_head(id).ok_or(Error::InvalidParameter {
            name: "id",
            reason: "no such bead",
        })?;
        let a = self.arrays();
        let mut b = head;
        loop {
            let k = a.slot[b as usize] as usize;
            a.x[k] += dr[0];
            a.y[k] += dr[1];
            a.z[k] += dr[2];
            a.vx[k] += dv[0];
            a.vy[k] += dv[1];
            a.vz[k] += dv[2];
            b = a.next[b as usize];
            if b == NONE {
                break;
            }
        }
        Ok(())
    }

    /// The total virial Σ r_ij ⊗ F_ij of the last force evaluation (pairs, bonds).
    #[inline]
    pub fn virial(&self) -> &TotalVirial {
        &self.virial
    }

    /// Velocities drawn from the Maxwell distribution at k_BT (mass 1), plus the
    /// boundary's streaming velocity, with the total peculiar momentum removed
    /// (in-plane, v_z = 0, in 2D). Deterministic in `seed`.
    pub fn thermalize(&mut self, kbt: f64, seed: u64) -> Result<(), Error> {
        crate::error::positive(kbt, "kbt")?;
        let n = self.n;
        if n == 0 {
            return Ok(());
        }
        let mut rng = crate::rng::CounterRng::new(seed, 7);
        let s = libm::sqrt(kbt);
        let b = self.boundary;
        let a = self.arrays();
        let mut p = [0.0; 3];
        let planar = b.is_2d();
        for id in 0..n {
            let k = a.slot[id] as usize;
            let v = if planar {
                [s * rng.gaussian(), s * rng.gaussian(), 0.0]
            } else {
                [s * rng.gaussian(), s * rng.gaussian(), s * rng.gaussian()]
            };
            a.vx[k] = v[0];
            a.vy[k] = v[1];
            a.vz[k] = v[2];
            p[0] += v[0];
            p[1] += v[1];
            p[2] += v[2];
        }
        for k in 0..n {
            let u = b.streaming_velocity([a.x[k], a.y[k], a.z[k]]);
            a.vx[k] += u[0] - p[0] / n as f64;
            a.vy[k] += u[1] - p[1] / n as f64;
            a.vz[k] += u[2] - p[2] / n as f64;
        }
        self.forces_valid = false;
        Ok(())
    }

    /// One Groot–Warren step of Δt with no external force.
    #[inline]
    pub fn step(&mut self) -> Result<(), Error> {
        self.step_with(&mut NoExternal, &mut NoVirial)
    }

    /// `steps` steps of [`Self::step`]. Only the last step's total virial is observable
    /// ([`Self::virial`], [`Self::stress`]), so the steps before it skip accumulating it
    /// (as LAMMPS computes the virial only on output steps); the trajectory is the same
    /// bits as `steps` calls of [`Self::step`].
    pub fn run(&mut self, steps: u64) -> Result<(), Error> {
        for s in 0..steps {
            if s + 1 < steps {
                self.advance::<_, _, false>(&mut NoExternal, &mut NoVirial)?;
            } else {
                self.step()?;
            }
        }
        Ok(())
    }

    /// One Groot–Warren step with an external force on every bead and an extra virial
    /// sink (e.g. a region's virial, `dpd::stress::RegionVirial`). The box's own total
    /// virial is always updated.
    ///
    /// Allocation-free. On error (a bond reaching R₀, a non-finite state) the box is left
    /// mid-step: restore it from a saved state before going on.
    pub fn step_with<E: ExternalForce, V: VirialSink>(
        &mut self,
        ext: &mut E,
        virial: &mut V,
    ) -> Result<(), Error> {
        self.advance::<E, V, true>(ext, virial)
    }

    /// [`Self::step_with`]; with `TOTAL == false` the box's total virial is not
    /// accumulated (left zero until a step that does).
    pub(crate) fn advance<E: ExternalForce, V: VirialSink, const TOTAL: bool>(
        &mut self,
        ext: &mut E,
        virial: &mut V,
    ) -> Result<(), Error> {
        self.ensure_forces(ext)?;
        let dt = self.params.dt;
        self.boundary.advance(dt);
        let (n, b, lambda) = (self.n, self.boundary, self.params.lambda);
        integrator::drift(&mut self.arrays(), n, &b, dt, lambda)?;
        self.step += 1;
        self.time += dt;
        let step = self.step;
        self.compute_forces::<E, V, TOTAL>(step, ext, virial)?;
        integrator::kick(&mut self.arrays(), n, dt)
    }

    /// If the stored forces are stale (start of a run, after edits), wraps the beads into
    /// the box and evaluates the forces of the current state with ṽ = v; the first part
    /// of every step. Boundary treatments that change the boundary between steps
    /// (`dpd::flow_box`) call it first, so that the forces of time t belong to the
    /// boundary of time t.
    pub(crate) fn ensure_forces<E: ExternalForce>(&mut self, ext: &mut E) -> Result<(), Error> {
        if self.forces_valid {
            return Ok(());
        }
        let n = self.n;
        let b = self.boundary;
        let a = &mut self.arrays();
        for k in 0..n {
            let mut r = [a.x[k], a.y[k], a.z[k]];
            let mut vx = [a.vx[k]];
            let old = r;
            b.wrap(&mut r, &mut vx);
            let dv = b.wrap_velocity_change(old, r);
            a.x[k] = r[0];
            a.y[k] = r[1];
            a.z[k] = r[2];
            a.vx[k] = vx[0] + dv[0];
            a.vy[k] += dv[1];
            a.vz[k] += dv[2];
            a.wx[k] = a.vx[k];
            a.wy[k] = a.vy[k];
            a.wz[k] = a.vz[k];
        }
        let step = self.step;
        self.compute_forces::<E, NoVirial, false>(step, ext, &mut NoVirial)?;
        self.forces_valid = true;
        Ok(())
    }

    /// Sorts into cells and evaluates all forces at the stored positions and ṽ,
    /// keyed on `step`.
    fn compute_forces<E: ExternalForce, V: VirialSink, const TOTAL: bool>(
        &mut self,
        step: u64,
        ext: &mut E,
        virial: &mut V,
    ) -> Result<(), Error> {
        let n = self.n;
        let grid = self.grid;
        let b = self.boundary;
        let kernel =
            DpdPair::new(&self.params, self.seed, step).with_random_virial(self.random_virial);
        let bond = FeneBond::new(&self.fene);
        let mut total = TotalVirial::default();
        let cap = self.cap;
        let a = &mut split(&mut self.storage, cap);
        // λ = ½: ṽ = v, the w arrays are neither written nor sorted.
        let with_w = self.params.lambda != 0.5;
        grid.sort(a, n, with_w);
        a.fx[..n].fill(0.0);
        a.fy[..n].fill(0.0);
        a.fz[..n].fill(0.0);
        total.pair = grid.pair_forces::<_, _, TOTAL>(a, &b, &kernel, virial, with_w);
        // Bonds in slot (cell) order: bead i streams through memory and its bonded
        // successor j lies in a nearby cell, so the loop stays in cache.
        // `sort` left each slot's bonded successor's slot in `scratch`.
        for i in 0..n {
            let j = a.scratch[i];
            if j == NONE {
                continue;
            }
            let j = j as usize;
            let ri = [a.x[i], a.y[i], a.z[i]];
            let d = b.minimum_image_inside([ri[0] - a.x[j], ri[1] - a.y[j], ri[2] - a.z[j]]);
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let s = bond.scale(r2, a.id[i], a.id[j])?;
            let f = [s * d[0], s * d[1], s * d[2]];
            a.fx[i] += f[0];
            a.fy[i] += f[1];
            a.fz[i] += f[2];
            a.fx[j] -= f[0];
            a.fy[j] -= f[1];
            a.fz[j] -= f[2];
            let rj = [a.x[j], a.y[j], a.z[j]];
            if TOTAL {
                total.bond(ri, rj, d, f);
            }
            virial.bond(ri, rj, d, f);
        }
        if let Some((delta, c)) = ext.in_plane_linear() {
            // F_z = 0: adding +0 to f_z is a no-op (a force sum that starts at +0 is
            // never −0), so f_z is left alone.
            let (x, y) = (&a.x[..n], &a.y[..n]);
            let (fx, fy) = (&mut a.fx[..n], &mut a.fy[..n]);
            for (((fx, fy), x), y) in fx.iter_mut().zip(fy).zip(x).zip(y) {
                *fx += delta * (x - c[0]);
                *fy += delta * (y - c[1]);
            }
        } else if ext.is_active() {
            let planar = b.is_2d();
            for k in 0..n {
                let mut f = ext.force(
                    a.id[k],
                    [a.x[k], a.y[k], a.z[k]],
                    if with_w {
                        [a.wx[k], a.wy[k], a.wz[k]]
                    } else {
                        [a.vx[k], a.vy[k], a.vz[k]]
                    },
                );
                if planar {
                    f[2] = 0.0;
                }
                a.fx[k] += f[0];
                a.fy[k] += f[1];
                a.fz[k] += f[2];
            }
        }
        self.virial = total;
        Ok(())
    }

    /// The Irving–Kirkwood stress tensor of the whole box at the end of the last step
    /// (see [`super::stress::irving_kirkwood_stress`]).
    pub fn stress(&self) -> SymMat3 {
        super::stress::irving_kirkwood_stress(self)
    }
}

fn split<S: Storage>(s: &mut S, cap: usize) -> Arrays<'_> {
    let (reals, ints) = s.parts_mut();
    arrays_mut(reals, ints, cap)
}

fn check_vec(v: [f64; 3], what: &'static str) -> Result<(), Error> {
    for c in v {
        finite(c, what)?;
    }
    Ok(())
}

impl<S: Storage> core::fmt::Debug for DpdBox<S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("DpdBox")
            .field("beads", &self.n)
            .field("capacity", &self.cap)
            .field("bonds", &self.n_bonds)
            .field("step", &self.step)
            .field("boundary", &self.boundary)
            .finish()
    }
}

/// Complete state save/restore of a box (added for the closures' checkpoints, `dpd::abc`
/// and `closure::MicroDpd`): every array by slot (so the slot order — and with it the
/// summation order of the next steps — is kept), the clock, the boundary and the
/// parameters. Restoring and continuing equals never stopping, bitwise.
impl<S: Storage> DpdBox<S> {
    /// Words (8 bytes) of the fixed part of a state.
    const STATE_FIXED_WORDS: usize = 2 + 8 + 8 + 2 + (3 + 2 + 3 + 1 + 9) + 12;
    /// Words per bead: x y z, v, f; id (per slot); slot, next, head (per id).
    const STATE_WORDS_PER_BEAD: usize = 9 + 4;

    /// Bytes of a saved state of this box ([`Self::save_state`]).
    pub fn state_bytes(&self) -> usize {
        8 * (Self::STATE_FIXED_WORDS + Self::STATE_WORDS_PER_BEAD * self.n)
    }

    /// Writes the complete state into `buf`; returns the bytes written.
    pub fn save_state(&self, buf: &mut [u8]) -> Result<usize, Error> {
        use crate::checkpoint::{StateWriter, TAG_DPD_BOX};
        let mut w = StateWriter::new(buf, self.state_bytes(), TAG_DPD_BOX)?;
        w.u64(self.n as u64);
        w.u64(self.seed);
        w.u64(self.step);
        w.f64(self.time);
        w.u64(self.forces_valid as u64);
        w.u64(self.n_bonds as u64);
        w.u64(self.n_chains as u64);
        w.u64(self.dimension() as u64);
        let p = &self.params;
        for x in [p.density, p.a, p.gamma, p.kbt, p.rc, p.dt, p.lambda, p.s] {
            w.f64(x);
        }
        w.f64(self.fene.k);
        w.f64(self.fene.r0);
        let b = &self.boundary;
        for x in b.lengths() {
            w.f64(x);
        }
        match b.kind() {
            super::boundary::BoundaryKind::Periodic => {
                w.u64(0);
                w.f64(0.0);
            }
            super::boundary::BoundaryKind::LeesEdwards { shear_rate } => {
                w.u64(1);
                w.f64(shear_rate);
            }
        }
        for o in b.open() {
            w.u64(o as u64);
        }
        w.f64(b.offset());
        for row in b.image_gradient() {
            for x in row {
                w.f64(x);
            }
        }
        w.sym(&self.virial.pair);
        w.sym(&self.virial.bond);
        let a = self.arrays_ref();
        for arr in [a.x, a.y, a.z, a.vx, a.vy, a.vz, a.fx, a.fy, a.fz] {
            for &x in arr {
                w.f64(x);
            }
        }
        for arr in [a.id, a.slot, a.next, a.head] {
            for &x in arr {
                w.u64(x as u64);
            }
        }
        Ok(w.finish())
    }

    /// Restores a state written by [`Self::save_state`] of a box with the same capacity
    /// or less beads than this one's capacity and of the same dimension (a 2D state is
    /// refused by a 3D box and vice versa). Checks the parameters, the boundary and
    /// the bead tables (ids a permutation, bonds within the box); on error
    /// ([`Error::InvalidState`], …) the box is left unchanged.
    pub fn restore_state(&mut self, buf: &[u8]) -> Result<(), Error> {
        use crate::checkpoint::{StateReader, TAG_DPD_BOX};
        let bad = |reason| Error::InvalidState { reason };
        let mut r = StateReader::new(buf, TAG_DPD_BOX)?;
        let n = r.u64()? as usize;
        if n > self.cap {
            return Err(bad("more beads than this box's capacity"));
        }
        let seed = r.u64()?;
        let step = r.u64()?;
        let time = r.f64()?;
        let forces_valid = r.u64()? != 0;
        let n_bonds = r.u64()? as usize;
        let n_chains = r.u64()? as usize;
        // The dimension word (0 in states written before 2D boxes existed: 3D).
        let dim = match r.u64()? {
            0 | 3 => 3,
            2 => 2,
            _ => return Err(bad("unknown dimension")),
        };
        if dim != self.dimension() {
            return Err(bad("the state is of another dimension than this box"));
        }
        let mut pv = [0.0; 8];
        for x in pv.iter_mut() {
            *x = r.f64()?;
        }
        let params = DpdParams {
            density: pv[0],
            a: pv[1],
            gamma: pv[2],
            kbt: pv[3],
            rc: pv[4],
            dt: pv[5],
            lambda: pv[6],
            s: pv[7],
        };
        let fene = FeneParams {
            k: r.f64()?,
            r0: r.f64()?,
        };
        params
            .validate()
            .map_err(|_| bad("invalid DPD parameters"))?;
        fene.validate()
            .map_err(|_| bad("invalid FENE parameters"))?;
        let lengths = [r.f64()?, r.f64()?, r.f64()?];
        let kind = match (r.u64()?, r.f64()?) {
            (0, _) => super::boundary::BoundaryKind::Periodic,
            (1, g) => super::boundary::BoundaryKind::LeesEdwards { shear_rate: g },
            _ => return Err(bad("unknown boundary kind")),
        };
        let open = [r.u64()? != 0, r.u64()? != 0, r.u64()? != 0];
        let offset = r.f64()?;
        let mut g = [[0.0; 3]; 3];
        for row in g.iter_mut() {
            for x in row.iter_mut() {
                *x = r.f64()?;
            }
        }
        let mut boundary =
            Boundary::with_dimension(dim, lengths, super::boundary::BoundaryKind::Periodic)
                .map_err(|_| bad("invalid box lengths"))?;
        boundary
            .set_open(open)
            .map_err(|_| bad("invalid open faces"))?;
        boundary
            .set_kind(kind)
            .map_err(|_| bad("invalid boundary kind"))?;
        boundary
            .set_offset(offset)
            .map_err(|_| bad("invalid offset"))?;
        boundary
            .set_image_gradient(g)
            .map_err(|_| bad("invalid image gradient"))?;
        let mut grid = CellGrid::for_boundary(&boundary, params.rc, self.cap - 1)
            .map_err(|_| bad("cells do not fit"))?;
        // The backend is this box's choice, not part of the state.
        grid.set_pair_backend(self.grid.pair_backend())?;
        let virial = TotalVirial {
            pair: r.sym()?,
            bond: r.sym()?,
        };
        finite(time, "time").map_err(|_| bad("non-finite time"))?;
        // Check the bead tables before touching the box.
        let reals_at = 8 * (Self::STATE_FIXED_WORDS);
        let ints_at = reals_at + 8 * 9 * n;
        if buf.len() < ints_at + 8 * 4 * n {
            return Err(bad("state buffer truncated"));
        }
        let word = |k: usize| -> u64 {
            let mut b = [0u8; 8];
            b.copy_from_slice(&buf[k..k + 8]);
            u64::from_le_bytes(b)
        };
        for k in 0..9 * n {
            if !f64::from_bits(word(reals_at + 8 * k)).is_finite() {
                return Err(bad("non-finite bead state"));
            }
        }
        let int = |table: usize, k: usize| word(ints_at + 8 * (table * n + k));
        for k in 0..n {
            let (id, slot, next, head) = (int(0, k), int(1, k), int(2, k), int(3, k));
            if id as usize >= n || int(1, id as usize) != k as u64 {
                return Err(bad("bead ids are not a permutation of the slots"));
            }
            if slot as usize >= n
                || (next != NONE as u64 && next as usize >= n)
                || head as usize >= n
            {
                return Err(bad("bond table out of range"));
            }
        }
        let cap = self.cap;
        let a = &mut split(&mut self.storage, cap);
        let reals: [&mut [f64]; 9] = [
            &mut *a.x, &mut *a.y, &mut *a.z, &mut *a.vx, &mut *a.vy, &mut *a.vz, &mut *a.fx,
            &mut *a.fy, &mut *a.fz,
        ];
        for (t, arr) in reals.into_iter().enumerate() {
            for (k, x) in arr.iter_mut().take(n).enumerate() {
                *x = f64::from_bits(word(reals_at + 8 * (t * n + k)));
            }
        }
        let ints: [&mut [u32]; 4] = [&mut *a.id, &mut *a.slot, &mut *a.next, &mut *a.head];
        for (t, arr) in ints.into_iter().enumerate() {
            for (k, x) in arr.iter_mut().take(n).enumerate() {
                *x = int(t, k) as u32;
            }
        }
        self.n = n;
        self.params = params;
        self.fene = fene;
        self.boundary = boundary;
        self.grid = grid;
        self.seed = seed;
        self.step = step;
        self.time = time;
        self.forces_valid = forces_valid;
        self.virial = virial;
        self.n_bonds = n_bonds;
        self.n_chains = n_chains;
        Ok(())
    }

    /// The box lengths and cut-off recorded in a saved state (to check a state against
    /// its owner before restoring it).
    pub(crate) fn peek_state(buf: &[u8]) -> Result<([f64; 3], f64), Error> {
        use crate::checkpoint::{StateReader, TAG_DPD_BOX};
        let mut r = StateReader::new(buf, TAG_DPD_BOX)?;
        for _ in 0..8 + 4 {
            r.u64()?;
        }
        let rc = r.f64()?;
        for _ in 0..3 + 2 {
            r.u64()?;
        }
        Ok(([r.f64()?, r.f64()?, r.f64()?], rc))
    }

    /// The boundary, mutable, for boundary treatments that change it between steps
    /// (`dpd::abc`); the stored forces are kept.
    pub(crate) fn boundary_mut(&mut self) -> &mut Boundary {
        &mut self.boundary
    }

    /// Replaces the boundary between steps (a periodic lattice that deforms with the flow,
    /// `dpd::flow_box`: new lengths, Lees–Edwards offset and image velocities) and
    /// re-derives the cell counts within the fixed cell capacity (allocation-free). Errors,
    /// leaving the box unchanged, if an edge is below 3 r_c or the cells do not fit. The
    /// stored forces are kept; the beads are wrapped into the new box at the next step.
    pub(crate) fn set_boundary(&mut self, boundary: Boundary) -> Result<(), Error> {
        if boundary.dimension() != self.boundary.dimension() {
            return Err(Error::InvalidParameter {
                name: "boundary",
                reason: "has another dimension than the box",
            });
        }
        let grid = CellGrid::for_boundary(&boundary, self.params.rc, self.cap - 1)?;
        self.boundary = boundary;
        self.grid = grid;
        Ok(())
    }

    /// A rigid change of coordinates of every bead, a rotation R about z (`rot`, the 2×2
    /// in-plane block, orthogonal) followed by a translation: r ← R(r − `from`) + `to`,
    /// v ← R v + `dv`, F ← R F. DPD and FENE forces are rotation covariant and the pair
    /// noise is a scalar per pair, so the stored forces stay valid (`dpd::flow_box`
    /// re-aligns its frame with the deforming lattice by this map every step).
    pub(crate) fn change_frame(
        &mut self,
        rot: [[f64; 2]; 2],
        from: [f64; 3],
        to: [f64; 3],
        dv: [f64; 3],
    ) {
        let n = self.n;
        let planar = self.boundary.is_2d();
        let a = &mut self.arrays();
        let [[r00, r01], [r10, r11]] = rot;
        // One pass per pair of arrays, over slices of length n (no bounds checks: the
        // compiler vectorises each).
        for (x, y) in a.x[..n].iter_mut().zip(&mut a.y[..n]) {
            let (dx, dy) = (*x - from[0], *y - from[1]);
            *x = r00 * dx + r01 * dy + to[0];
            *y = r10 * dx + r11 * dy + to[1];
        }
        for (vx, vy) in a.vx[..n].iter_mut().zip(&mut a.vy[..n]) {
            let (ux, uy) = (*vx, *vy);
            *vx = r00 * ux + r01 * uy + dv[0];
            *vy = r10 * ux + r11 * uy + dv[1];
        }
        for (fx, fy) in a.fx[..n].iter_mut().zip(&mut a.fy[..n]) {
            let (gx, gy) = (*fx, *fy);
            *fx = r00 * gx + r01 * gy;
            *fy = r10 * gx + r11 * gy;
        }
        // A 2D box has z = v_z = 0 and Σv_z = 0, so from_z = to_z (the edge is kept)
        // and dv_z = −0: both updates are exact no-ops there.
        if !planar {
            for z in &mut a.z[..n] {
                *z = *z - from[2] + to[2];
            }
            for vz in &mut a.vz[..n] {
                *vz += dv[2];
            }
        }
    }

    /// Sets the position and velocity of bead `id` (a boundary treatment moving the beads
    /// of a chain one by one, `dpd::flow_box` re-seeding); unknown ids are ignored. The
    /// stored forces are kept (call [`Self::invalidate_forces`]); the bead is wrapped at
    /// the next step.
    pub(crate) fn set_bead(&mut self, id: u32, r: [f64; 3], v: [f64; 3]) {
        let Some(k) = self.slot_of(id) else {
            return;
        };
        let a = &mut self.arrays();
        a.x[k] = r[0];
        a.y[k] = r[1];
        a.z[k] = r[2];
        a.vx[k] = v[0];
        a.vy[k] = v[1];
        a.vz[k] = v[2];
    }

    /// Sets the boundary's image velocity gradient (see [`Boundary::set_image_gradient`]);
    /// the stored forces are kept (the change acts from the next force evaluation).
    pub fn set_image_gradient(&mut self, g: [[f64; 3]; 3]) -> Result<(), Error> {
        self.boundary.set_image_gradient(g)
    }
}
