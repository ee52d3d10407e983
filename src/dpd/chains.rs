//! Monodisperse linear melts: a builder (random walks, then equilibration) and the chain
//! observables — bond length, end-to-end vector R_ee, radius of gyration R_g; and the
//! plain DPD fluid (no chains) built the same way.

use super::boundary::Boundary;
use super::params::{DpdParams, FeneParams};
use super::soa::{Storage, NONE};
use super::system::{DpdBox, MAX_BEADS};
use crate::error::{positive, Error};
use crate::rng::CounterRng;

/// A monodisperse melt of linear FENE chains filling a box at the DPD density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeltSpec {
    /// Beads per chain N (≥ 1).
    pub chain_length: usize,
    /// Initial bond length of the random walks (< R₀). Default 0.7 (as the LAMMPS
    /// reference melt's generator).
    pub bond_length: f64,
    /// Seed of the random walks, of the initial velocities and of the pair noise.
    pub seed: u64,
    /// Steps of equilibration after the walks are laid down.
    pub equilibration_steps: u64,
}

impl MeltSpec {
    /// Chains of `chain_length` beads, bond 0.7, no equilibration.
    pub fn new(chain_length: usize, seed: u64) -> Self {
        MeltSpec {
            chain_length,
            bond_length: 0.7,
            seed,
            equilibration_steps: 0,
        }
    }
}

/// The bead storage a melt of chains of `chain_length` beads needs in `boundary`'s box at
/// number density `density`: ⌊ρV/N⌋·N beads (what [`build_melt`] lays down), and at least
/// the 28 every [`DpdBox`] needs. Errors: `chain_length` = 0, or more than [`MAX_BEADS`]
/// beads (or a NaN count).
pub fn melt_capacity(
    density: f64,
    boundary: &Boundary,
    chain_length: usize,
) -> Result<usize, Error> {
    if chain_length == 0 {
        return Err(Error::InvalidParameter {
            name: "chain_length",
            reason: "must be ≥ 1",
        });
    }
    let beads = libm::floor(density * boundary.volume());
    if beads.is_nan() || beads > MAX_BEADS as f64 {
        return Err(Error::Capacity {
            what: "DPD box beads",
            capacity: MAX_BEADS,
            requested: if beads.is_nan() {
                usize::MAX
            } else {
                beads as usize
            },
        });
    }
    Ok(((beads as usize / chain_length) * chain_length).max(28))
}

/// Builds a melt of ⌊ρV/N⌋ chains of N beads in `boundary`'s box: each chain a random
/// walk of fixed bond length and uniformly random directions from a uniformly random
/// start (beads wrapped into the box; in a 2D box, V the area, the walk and the
/// velocities in the plane); Maxwell velocities at k_BT; then
/// `equilibration_steps` DPD steps (the soft DPD repulsion needs no push-off). Errors
/// (nothing built) on bad parameters, a bond length ≥ R₀, or too little storage.
pub fn build_melt<S: Storage>(
    storage: S,
    params: DpdParams,
    fene: FeneParams,
    boundary: Boundary,
    spec: &MeltSpec,
) -> Result<DpdBox<S>, Error> {
    positive(spec.bond_length, "bond_length")?;
    if spec.chain_length == 0 {
        return Err(Error::InvalidParameter {
            name: "chain_length",
            reason: "must be ≥ 1",
        });
    }
    let mut b = DpdBox::new(storage, params, fene, boundary, spec.seed)?;
    if spec.chain_length > 1 && spec.bond_length >= fene.r0 {
        return Err(Error::BondOverstretched {
            i: 0,
            j: 1,
            r: spec.bond_length,
            r0: fene.r0,
        });
    }
    let n_beads = libm::floor(params.density * boundary.volume()) as usize;
    let n_chains = n_beads / spec.chain_length;
    let total = n_chains * spec.chain_length;
    if total > b.capacity() {
        return Err(Error::Capacity {
            what: "DPD box beads",
            capacity: b.capacity(),
            requested: total,
        });
    }
    let l = boundary.lengths();
    let planar = boundary.is_2d();
    let mut rng = CounterRng::new(spec.seed, 1);
    for _ in 0..n_chains {
        let mut r = if planar {
            [rng.uniform() * l[0], rng.uniform() * l[1], 0.0]
        } else {
            [
                rng.uniform() * l[0],
                rng.uniform() * l[1],
                rng.uniform() * l[2],
            ]
        };
        for k in 0..spec.chain_length {
            if k > 0 {
                let e = if planar {
                    let phi = 2.0 * core::f64::consts::PI * rng.uniform();
                    [libm::cos(phi), libm::sin(phi), 0.0]
                } else {
                    rng.unit_vector()
                };
                for d in 0..3 {
                    r[d] += spec.bond_length * e[d];
                }
            }
            b.push_chain_bead(r, k == 0, k + 1 == spec.chain_length);
        }
    }
    b.thermalize(params.kbt, spec.seed ^ 0x7E57)?;
    b.run(spec.equilibration_steps)?;
    Ok(b)
}

/// Builds a plain DPD fluid — single beads, no bonds, so no FENE parameters to choose:
/// ⌊ρV⌋ beads at uniformly random positions with Maxwell velocities at k_BT, then
/// `equilibration_steps` DPD steps (the standard fluid of Groot & Warren, J. Chem. Phys.
/// 107, 4423 (1997), at [`DpdParams::STANDARD`]). The box is [`build_melt`]'s with chains
/// of one bead, bit for bit; `storage` needs [`melt_capacity`]`(ρ, boundary, 1)` beads.
pub fn build_fluid<S: Storage>(
    storage: S,
    params: DpdParams,
    boundary: Boundary,
    seed: u64,
    equilibration_steps: u64,
) -> Result<DpdBox<S>, Error> {
    let mut spec = MeltSpec::new(1, seed);
    spec.equilibration_steps = equilibration_steps;
    build_melt(storage, params, FeneParams::DEFAULT, boundary, &spec)
}

impl<S: Storage> DpdBox<S> {
    /// The ids of the first beads of all chains with at least one bond.
    pub fn chain_heads(&self) -> impl Iterator<Item = u32> + '_ {
        let a = self.arrays_ref();
        (0..self.len() as u32)
            .filter(move |&id| a.head[id as usize] == id && a.next[id as usize] != NONE)
    }

    /// Unwrapped positions of the chain starting at `head`, relative to the head, bead by
    /// bead (minimum-image bond vectors): calls `f(k, r_k − r_head)`. Returns N.
    pub fn walk_chain(&self, head: u32, mut f: impl FnMut(usize, [f64; 3])) -> usize {
        let a = self.arrays_ref();
        if head as usize >= self.len() {
            return 0;
        }
        let bd = self.boundary();
        let mut id = head;
        let mut rel = [0.0f64; 3];
        let mut k = 0;
        loop {
            f(k, rel);
            k += 1;
            let next = a.next[id as usize];
            if next == NONE {
                return k;
            }
            let (i, j) = (a.slot[id as usize] as usize, a.slot[next as usize] as usize);
            let (d, _) = bd.minimum_image([a.x[j] - a.x[i], a.y[j] - a.y[i], a.z[j] - a.z[i]]);
            for c in 0..3 {
                rel[c] += d[c];
            }
            id = next;
        }
    }

    /// End-to-end vector R_ee = r_N − r_1 of the chain starting at `head`.
    pub fn end_to_end(&self, head: u32) -> [f64; 3] {
        let mut last = [0.0; 3];
        self.walk_chain(head, |_, r| last = r);
        last
    }

    /// Squared radius of gyration R_g² = (1/N) Σ |r_k − r_cm|² of the chain at `head`.
    pub fn radius_of_gyration2(&self, head: u32) -> f64 {
        let (mut s1, mut s2) = ([0.0f64; 3], 0.0);
        let n = self.walk_chain(head, |_, r| {
            for c in 0..3 {
                s1[c] += r[c];
            }
            s2 += r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
        });
        if n == 0 {
            return 0.0;
        }
        let nf = n as f64;
        s2 / nf - (s1[0] * s1[0] + s1[1] * s1[1] + s1[2] * s1[2]) / (nf * nf)
    }

    /// Chain observables averaged over all chains: see [`ChainStats`].
    pub fn chain_stats(&self) -> ChainStats {
        let mut st = ChainStats::default();
        let mut n_bonds = 0usize;
        let mut bond_sum = 0.0;
        for h in self.chain_heads() {
            let mut prev = [0.0; 3];
            self.walk_chain(h, |k, r| {
                if k > 0 {
                    let d = [r[0] - prev[0], r[1] - prev[1], r[2] - prev[2]];
                    let l = libm::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                    bond_sum += l;
                    n_bonds += 1;
                    if l > st.max_bond {
                        st.max_bond = l;
                    }
                }
                prev = r;
            });
            let e = self.end_to_end(h);
            st.ree2 += e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
            st.rg2 += self.radius_of_gyration2(h);
            st.chains += 1;
        }
        if st.chains > 0 {
            st.ree2 /= st.chains as f64;
            st.rg2 /= st.chains as f64;
        }
        if n_bonds > 0 {
            st.mean_bond = bond_sum / n_bonds as f64;
        }
        st
    }
}

/// Chain observables of one configuration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChainStats {
    /// Number of chains (with at least one bond).
    pub chains: usize,
    /// Mean bond length ⟨b⟩.
    pub mean_bond: f64,
    /// Longest bond.
    pub max_bond: f64,
    /// Mean squared end-to-end distance ⟨R_ee²⟩.
    pub ree2: f64,
    /// Mean squared radius of gyration ⟨R_g²⟩.
    pub rg2: f64,
}
