//! The drivers' LHMM runs on one process or on MPI ranks (feature `mpi`; docs/mpi.md,
//! "Adopting it in the drivers").
//!
//! - [`Ranks`] — this process's place in the run: without the feature, or when MPI gives
//!   one rank, rank 0 of 1; under `mpirun -np K`, rank r of K (`MPI_COMM_WORLD`, threads
//!   `FUNNELED`: only the main thread calls MPI). Rank 0 alone prints and writes
//!   ([`Ranks::is_root`]); [`Ranks::exit`] ends every rank with one agreed status.
//! - [`points`] and [`coupled`] — the material points and the coupled solver of one
//!   LHMM run: on one rank the plain [`Lhmm`] stepped by [`Lhmm::step_with`] all points
//!   here (as [`Lhmm::step`], timed), on K > 1 ranks [`DistributedLhmm`] (each rank
//!   builds and advances its own points, every rank holds the whole flow). A point's
//!   closure is built by `make(id)` from its id alone, so every particle's position,
//!   velocity and τ_p is bitwise the same for any number of ranks ([`state_hash`]).
//! - [`Runner::times`] — this rank's time in the boxes and in the exchange collectives,
//!   [`Ranks::gather`] collects them on rank 0 for the report.

#![allow(dead_code)]

use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use glam::DMat2;
use lhmm::closure::{StressClosure, UnitsMapping};
use lhmm::coupling::distributed::{AdvanceClosures, AllHere, RankPoint};
use lhmm::coupling::{Exchange, Lhmm, MaterialPoint};
use lhmm::sph::Sph;
use lhmm::Error;

#[cfg(feature = "mpi")]
use lhmm::coupling::mpi::{build_points, DistributedLhmm};
#[cfg(feature = "mpi")]
use mpi::collective::SystemOperation;
#[cfg(feature = "mpi")]
use mpi::topology::SimpleCommunicator;
#[cfg(feature = "mpi")]
use mpi::traits::{Communicator, CommunicatorCollectives, Root};

/// This process's place in the run (module docs).
pub struct Ranks {
    rank: usize,
    size: usize,
    #[cfg(feature = "mpi")]
    world: Option<SimpleCommunicator>,
    #[cfg(feature = "mpi")]
    universe: Option<mpi::environment::Universe>,
}

impl Ranks {
    /// Joins the run: MPI initialised with the feature (a process started without
    /// `mpirun` is one rank), else rank 0 of 1. Exits with `cli::EXIT_FAILED` if MPI
    /// cannot be initialised.
    pub fn init() -> Ranks {
        #[cfg(feature = "mpi")]
        {
            let Some((universe, _)) = mpi::initialize_with_threading(mpi::Threading::Funneled)
            else {
                eprintln!("error: MPI could not be initialised");
                std::process::exit(crate::cli::EXIT_FAILED)
            };
            let world = universe.world();
            Ranks {
                rank: world.rank() as usize,
                size: world.size() as usize,
                world: Some(world),
                universe: Some(universe),
            }
        }
        #[cfg(not(feature = "mpi"))]
        Ranks { rank: 0, size: 1 }
    }

    /// This rank (0 .. [`Self::size`]).
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// The number of ranks.
    pub fn size(&self) -> usize {
        self.size
    }

    /// Whether this is rank 0, the one that prints and writes.
    pub fn is_root(&self) -> bool {
        self.rank == 0
    }

    /// The largest of every rank's `status` (0 = success), on every rank. Collective.
    pub fn agree_status(&self, status: i32) -> i32 {
        #[cfg(feature = "mpi")]
        if let Some(w) = &self.world {
            let mut all = 0i32;
            w.all_reduce_into(&status, &mut all, SystemOperation::max());
            return all;
        }
        status
    }

    /// Whether `ok` holds on every rank. Collective.
    pub fn all(&self, ok: bool) -> bool {
        self.agree_status(i32::from(!ok)) == 0
    }

    /// Ends this rank with the agreed status ([`Self::agree_status`]): MPI finalised, the
    /// same exit code on every rank. Collective.
    pub fn exit(&mut self, status: i32) -> ! {
        let status = self.agree_status(status);
        self.finalize();
        std::process::exit(status)
    }

    /// For an error every rank has alike (a bad command line, a case refused by its
    /// design): rank 0 prints `error: {msg}`, every rank exits with `status`. Not
    /// collective beyond MPI_Finalize.
    pub fn fail(&mut self, status: i32, msg: impl std::fmt::Display) -> ! {
        if self.is_root() {
            eprintln!("error: {msg}");
        }
        self.finalize();
        std::process::exit(status)
    }

    /// MPI_Finalize (the world communicator released first).
    fn finalize(&mut self) {
        #[cfg(feature = "mpi")]
        {
            self.world = None;
            self.universe = None;
        }
    }

    /// The output directory, created and checked (a file can be written in it) by rank
    /// 0; on failure rank 0 prints one line and every rank exits with
    /// `cli::EXIT_USAGE`. Collective.
    pub fn output_dir(&mut self, dir: &Path) -> PathBuf {
        let mut why = String::new();
        if self.is_root() {
            if let Err(e) = std::fs::create_dir_all(dir) {
                why = format!("cannot create the output directory {}: {e}", dir.display());
            } else {
                let probe = dir.join(".lhmm-write-check");
                match std::fs::write(&probe, b"") {
                    Ok(()) => {
                        let _ = std::fs::remove_file(&probe);
                    }
                    Err(e) => {
                        why = format!(
                            "cannot write in the output directory {}: {e}",
                            dir.display()
                        )
                    }
                }
            }
        }
        if !self.all(why.is_empty()) {
            self.fail(crate::cli::EXIT_USAGE, why)
        }
        dir.to_path_buf()
    }

    /// Every rank's `mine` on rank 0, in rank order (`None` elsewhere). Collective.
    pub fn gather<const N: usize>(&self, mine: [f64; N]) -> Option<Vec<[f64; N]>> {
        #[cfg(feature = "mpi")]
        if let Some(w) = &self.world {
            let root = w.process_at_rank(0);
            if !self.is_root() {
                root.gather_into(&mine[..]);
                return None;
            }
            let mut all = vec![0.0f64; N * self.size];
            root.gather_into_root(&mine[..], &mut all[..]);
            return Some(
                all.chunks_exact(N)
                    .map(|c| {
                        let mut row = [0.0; N];
                        row.copy_from_slice(c);
                        row
                    })
                    .collect(),
            );
        }
        Some(vec![mine])
    }

    /// The communicator a distributed run uses: `None` on one rank (the plain solver).
    #[cfg(feature = "mpi")]
    fn distributed(&self) -> Option<&SimpleCommunicator> {
        self.world.as_ref().filter(|_| self.size > 1)
    }
}

/// The material points of one LHMM run over `n` fluid particles: on one rank (or with
/// `ranks` = `None`, a run of this process alone) all of them built here by `make(id)`;
/// on K > 1 ranks the closures of this rank's own ids (stand-ins for the others,
/// `coupling::mpi::build_points`). Collective with `Some(ranks)`: the same error on every
/// rank.
pub fn points<C>(
    ranks: Option<&Ranks>,
    n: usize,
    mut make: impl FnMut(usize) -> Result<C, Error>,
) -> Result<Vec<MaterialPoint<RankPoint<C>>>, Error> {
    #[cfg(feature = "mpi")]
    if let Some(world) = ranks.and_then(Ranks::distributed) {
        return build_points(world, n, make);
    }
    let _ = ranks;
    (0..n)
        .map(|id| make(id).map(|c| MaterialPoint::new(RankPoint::Local(c))))
        .collect()
}

/// The coupled solver on the paper's exchange schedule (`Lhmm::with_exchange`) over
/// `points` from [`points`] with the same `ranks`. Collective with `Some(ranks)`.
pub fn coupled<'s, 'p, 'c, C: StressClosure + Send>(
    ranks: Option<&'c Ranks>,
    sph: Sph<'s>,
    points: &'p mut [MaterialPoint<RankPoint<C>>],
    map: UnitsMapping,
    exchange: Exchange,
) -> Result<Runner<'s, 'p, 'c, C>, Error> {
    #[cfg(feature = "mpi")]
    if let Some(world) = ranks.and_then(Ranks::distributed) {
        return DistributedLhmm::with_exchange(world, sph, points, map, exchange)
            .map(Runner::Distributed);
    }
    let _ = ranks;
    Ok(Runner::Plain {
        lhmm: Lhmm::with_exchange(sph, points, map, exchange)?,
        timed: Timed::default(),
        _ranks: PhantomData,
    })
}

/// [`AllHere`] with the time it spends advancing the points.
#[derive(Debug, Default)]
pub struct Timed {
    boxes: Duration,
}

impl<C: StressClosure + Send> AdvanceClosures<C> for Timed {
    fn advance(
        &mut self,
        points: &mut [MaterialPoint<C>],
        grads: &[DMat2],
        map: &UnitsMapping,
        dt_macro: f64,
    ) -> Result<(), Error> {
        let t = Instant::now();
        let done = AllHere.advance(points, grads, map, dt_macro);
        self.boxes += t.elapsed();
        done
    }
}

/// One LHMM run's solver: the plain [`Lhmm`] or its points spread over the ranks.
pub enum Runner<'s, 'p, 'c, C> {
    /// All points in this process (the steps of [`Lhmm::step`]).
    Plain {
        lhmm: Lhmm<'s, 'p, RankPoint<C>>,
        timed: Timed,
        _ranks: PhantomData<&'c Ranks>,
    },
    /// The points spread over the ranks of `MPI_COMM_WORLD`.
    #[cfg(feature = "mpi")]
    Distributed(DistributedLhmm<'s, 'p, 'c, C, SimpleCommunicator>),
}

impl<'s, 'p, C: StressClosure + Send> Runner<'s, 'p, '_, C> {
    /// One macro step (collective on K > 1 ranks: the same result on every rank).
    pub fn step(&mut self) -> Result<f64, Error> {
        match self {
            Runner::Plain { lhmm, timed, .. } => lhmm.step_with(timed),
            #[cfg(feature = "mpi")]
            Runner::Distributed(d) => d.step(),
        }
    }

    /// The coupled solver (its flow and held stresses are every rank's).
    pub fn lhmm(&self) -> &Lhmm<'s, 'p, RankPoint<C>> {
        match self {
            Runner::Plain { lhmm, .. } => lhmm,
            #[cfg(feature = "mpi")]
            Runner::Distributed(d) => d.lhmm(),
        }
    }

    /// The coupled solver, mutable: a change must be made on every rank alike.
    pub fn lhmm_mut(&mut self) -> &mut Lhmm<'s, 'p, RankPoint<C>> {
        match self {
            Runner::Plain { lhmm, .. } => lhmm,
            #[cfg(feature = "mpi")]
            Runner::Distributed(d) => d.lhmm_mut(),
        }
    }

    /// This rank's time advancing its boxes and waiting in the exchange collectives
    /// (zero on one rank).
    pub fn times(&self) -> (Duration, Duration) {
        match self {
            Runner::Plain { timed, .. } => (timed.boxes, Duration::ZERO),
            #[cfg(feature = "mpi")]
            Runner::Distributed(d) => (d.times().boxes, d.times().sync),
        }
    }

    /// The rank that owns the point at which the last failed step stopped, if a point
    /// failed (the same on every rank; 0 on one rank).
    pub fn failed_rank(&self) -> Option<usize> {
        match self {
            Runner::Plain { .. } => None,
            #[cfg(feature = "mpi")]
            Runner::Distributed(d) => d.failed_point().map(|f| f.rank),
        }
    }
}

/// FNV-1a (64 bit) of every particle's position, velocity and extra stress τ_p (all
/// six components), as little-endian `f64` bits in particle order: the same for any
/// number of ranks, as the flow is.
pub fn state_hash(sph: &Sph<'_>) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let mut feed = |x: f64| {
        for b in x.to_le_bytes() {
            hash = (hash ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for (i, (x, v)) in sph.positions().iter().zip(sph.velocities()).enumerate() {
        [x.x, x.y, v.x, v.y].into_iter().for_each(&mut feed);
        sph.extra_stress(i)
            .to_array()
            .into_iter()
            .for_each(&mut feed);
    }
    hash
}
