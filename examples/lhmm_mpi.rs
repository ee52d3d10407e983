//! The LHMM on MPI ranks: reverse (double) Poiseuille flow with one micro-DPD box per
//! SPH particle, the boxes spread over the ranks (`lhmm::coupling::mpi`,
//! docs/design.md §6, §9). Run it as
//!
//! ```text
//! cargo build --release --features mpi --example lhmm_mpi
//! mpirun -np 2 target/release/examples/lhmm_mpi --exchanges 10
//! ```
//!
//! The flow (replicated on every rank) is the paper's benchmark 1 reduced: a unit
//! periodic box of `n`² particles from rest, body force +g below y = ½ and −g above,
//! η_s = 0.1, the paper's exchange (λ* = 1: δt = k'·Δt_DPD in M̄ SPH steps of at most
//! half the stable step at rest), τ_p = α·dev σ_IK of an N-bead FENE melt in a
//! flow-following box per particle (box seeds `split_seed(seed, id)`). Rank 0 writes
//! `profile.csv` (y, ⟨v_x⟩, ⟨τ_p,xy⟩ in rows of particles) and prints the time per
//! exchange of each rank (boxes / synchronisation / the replicated SPH), the bytes
//! exchanged and an FNV-1a hash of the final state — the same hash for any `-np`.
//!
//! Exit status: 0 done, 1 the run failed (every rank reports the same error and the
//! failed point), 2 bad input.

#[path = "common/cli.rs"]
mod cli;

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use glam::DVec2;
use lhmm::closure::batch::MicroBoxParams;
use lhmm::closure::{MicroDpdRecipe, UnitsMapping};
use lhmm::coupling::mpi::{build_points, DistributedLhmm};
use lhmm::coupling::Exchange;
use lhmm::dpd::flow_box::FlowBoxParams;
use lhmm::dpd::{Boundary, BoundaryKind, DpdParams, FeneParams, HeapStorage, MeltSpec};
use lhmm::sph::setup::PeriodicBox;
use lhmm::sph::{BodyForce, Kernel, KernelKind, Sph, SphParams, SphStorage};
use mpi::traits::{Communicator, Root};

const STENCIL: usize = 48;
const RHO: f64 = 1.0;
const ETA_S: f64 = 0.1;

#[derive(Parser)]
#[command(
    about = "The LHMM under mpirun: reverse Poiseuille flow with one micro-DPD box per SPH \
             particle, the boxes spread over the ranks; rank 0 writes the profile",
    after_help = "Macro units: ρ = 1, box side 1, η_s = 0.1, λ* = 1. Exit status: 0 done, \
                  1 the run failed, 2 bad input."
)]
struct Args {
    /// SPH particles per side (n² boxes); ≥ 10 (the box must hold 3 kernel supports)
    #[arg(long, value_name = "N", value_parser = cli::count_usize, default_value_t = 12)]
    n: usize,
    /// Micro box edge in the flow plane [r_c] (box b × b × 3, 9b² beads); ≥ 5
    #[arg(long, value_name = "B", value_parser = cli::positive, default_value_t = 6.0)]
    micro_box: f64,
    /// Beads per chain
    #[arg(long, value_name = "N", value_parser = cli::count_usize, default_value_t = 8)]
    chain: usize,
    /// k': DPD steps per exchange; ≥ 1
    #[arg(long, value_name = "K", value_parser = cli::count, default_value_t = 8)]
    k_prime: u64,
    /// Exchanges to run; ≥ 1
    #[arg(long, value_name = "E", value_parser = cli::count_usize, default_value_t = 10)]
    exchanges: usize,
    /// Body force per unit mass, +g below y = ½, −g above; > 0
    #[arg(long, value_name = "G", value_parser = cli::positive, default_value_t = 0.5)]
    g: f64,
    /// α, the weight of the micro stress (the paper's eq. 3); > 0
    #[arg(long, value_name = "A", value_parser = cli::positive, default_value_t = 2e-3)]
    alpha: f64,
    /// Seed of the boxes (box k: split_seed(seed, k))
    #[arg(long, default_value_t = 16)]
    seed: u64,
    /// Output directory of rank 0 (created if missing)
    #[arg(long, value_name = "DIR", default_value = "out/lhmm_mpi")]
    out: PathBuf,
}

fn main() {
    // Every rank parses the same command line: a bad one stops all of them alike.
    let args: Args = cli::parse();
    if args.n < 10 {
        cli::fail(cli::EXIT_USAGE, "--n must be at least 10");
    }
    let Some(universe) = mpi::initialize() else {
        cli::fail(cli::EXIT_FAILED, "MPI could not be initialised");
    };
    let world = universe.world();
    let (rank, ranks) = (world.rank(), world.size());
    // Rank 0 checks the output directory and tells the others whether to go on.
    let mut go = 1u8;
    if rank == 0 {
        go = u8::from(std::fs::create_dir_all(&args.out).is_ok());
    }
    world.process_at_rank(0).broadcast_into(&mut go);
    let status = if go == 0 {
        if rank == 0 {
            eprintln!("error: cannot create {}", args.out.display());
        }
        cli::EXIT_USAGE
    } else {
        match run(&args, &world) {
            Ok(()) => {
                if rank == 0 {
                    println!("done on {ranks} rank(s)");
                }
                0
            }
            Err(msg) => {
                // Every rank has the same error; rank 0 says it.
                if rank == 0 {
                    eprintln!("error: {msg}");
                }
                cli::EXIT_FAILED
            }
        }
    };
    // MPI_Finalize on every rank, then the common status.
    drop(universe);
    std::process::exit(status);
}

fn run(args: &Args, world: &impl Communicator) -> Result<(), String> {
    let rank = world.rank();
    let err = |e: lhmm::Error| e.to_string();
    let dx = 1.0 / args.n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx).map_err(err)?;
    let pbox = PeriodicBox {
        dx,
        nx: args.n,
        ny: args.n,
    };
    let mut p =
        SphParams::new(kernel, pbox.domain().map_err(err)?, RHO, 10.0, ETA_S).map_err(err)?;
    p.shifting = 0.05;
    p.body_force = BodyForce::SplitY {
        y_split: 0.5,
        below: DVec2::new(args.g, 0.0),
        above: DVec2::new(-args.g, 0.0),
    };
    let cap = pbox.particles();
    let mut storage = SphStorage::new(Sph::storage_len(&p, cap, STENCIL).map_err(err)?);
    let mut sph = Sph::new(p, storage.buffers(), cap, STENCIL).map_err(err)?;
    pbox.fill(&mut sph, RHO).map_err(err)?;

    let mut melt = MeltSpec::new(args.chain, 0);
    melt.equilibration_steps = 100;
    let recipe = MicroDpdRecipe::new(
        DpdParams::STANDARD,
        FeneParams::DEFAULT,
        Boundary::new(
            [args.micro_box, args.micro_box, 3.0],
            BoundaryKind::Periodic,
        )
        .map_err(err)?,
        melt,
        MicroBoxParams::Flow(FlowBoxParams::DEFAULT),
        UnitsMapping::IDENTITY,
    )
    .map_err(err)?;
    let map = UnitsMapping::paper(args.alpha).map_err(err)?;
    sph.prepare().map_err(err)?;
    let interval = Exchange::from_micro(args.k_prime, DpdParams::STANDARD.dt, 1, &map)
        .map_err(err)?
        .interval();
    let m_bar = (interval / (0.5 * sph.stable_dt())).ceil().max(1.0) as usize;
    let ex = Exchange::new(interval / m_bar as f64, m_bar).map_err(err)?;

    let built = Instant::now();
    let mut points = build_points(world, sph.n_fluid(), |id| {
        recipe.build(HeapStorage::new(recipe.capacity()), args.seed, id)
    })
    .map_err(err)?;
    let build_s = built.elapsed().as_secs_f64();
    let mut lhmm = DistributedLhmm::with_exchange(world, sph, &mut points, map, ex).map_err(err)?;
    let own = *lhmm.ownership();
    if rank == 0 {
        println!(
            "{} boxes of {} beads over {} rank(s) ({}..{} points each); k' = {}, δt = {interval:.4}, M̄ = {m_bar}",
            own.points(),
            recipe.capacity(),
            own.ranks(),
            own.range_of(own.ranks() - 1).len(),
            own.range_of(0).len(),
            args.k_prime,
        );
    }
    let start = Instant::now();
    for _ in 0..args.exchanges * m_bar {
        if let Err(e) = lhmm.step() {
            return Err(match lhmm.failed_point() {
                Some(f) => format!(
                    "t = {:.4}: point {} (particle {}, rank {}): {e}",
                    lhmm.lhmm().sph().time(),
                    f.point,
                    f.particle,
                    f.rank
                ),
                None => format!("t = {:.4}: {e}", lhmm.lhmm().sph().time()),
            });
        }
    }
    let wall = start.elapsed().as_secs_f64();

    // Each rank's split of its time, gathered on rank 0 for the table.
    let t = lhmm.times();
    let mine = [
        t.boxes.as_secs_f64(),
        t.sync.as_secs_f64(),
        wall - t.boxes.as_secs_f64() - t.sync.as_secs_f64(),
        build_s,
    ];
    let root = world.process_at_rank(0);
    if rank != 0 {
        root.gather_into(&mine[..]);
        return Ok(());
    }
    let mut all = vec![0.0f64; 4 * own.ranks()];
    root.gather_into_root(&mine[..], &mut all[..]);
    let per = |s: f64| 1e3 * s / args.exchanges as f64;
    println!("rank  boxes [ms/exchange]  sync [ms/exchange]  SPH [ms/exchange]  build [s]");
    for (r, row) in all.chunks_exact(4).enumerate() {
        println!(
            "{r:>4}  {:>19.2}  {:>18.2}  {:>17.2}  {:>9.2}",
            per(row[0]),
            per(row[1]),
            per(row[2]),
            row[3]
        );
    }
    println!(
        "wall {:.3} s for {} exchanges: {:.2} ms per exchange, {:.3} ms per macro step; \
         all-gather {} B per exchange received by each rank",
        wall,
        args.exchanges,
        per(wall),
        1e3 * wall / (args.exchanges * m_bar) as f64,
        lhmm.stress_bytes()
    );
    let sph = lhmm.lhmm().sph();
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let mut feed = |x: f64| {
        for b in x.to_le_bytes() {
            hash = (hash ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for (x, v) in sph.positions().iter().zip(sph.velocities()) {
        [x.x, x.y, v.x, v.y].into_iter().for_each(&mut feed);
    }
    for pt in lhmm.lhmm().points() {
        pt.stress.to_array().into_iter().for_each(&mut feed);
    }
    println!("state hash {hash:016x} (the same for any number of ranks)");
    let (mut vx, mut txy, mut cnt) = (vec![0.0; args.n], vec![0.0; args.n], vec![0usize; args.n]);
    for (i, x) in sph.positions().iter().enumerate() {
        let k = ((x.y / dx) as usize).min(args.n - 1);
        vx[k] += sph.velocities()[i].x;
        txy[k] += sph.extra_stress(i).xy;
        cnt[k] += 1;
    }
    let mut csv = String::from("y,vx,tau_p_xy\n");
    for k in 0..args.n {
        let c = cnt[k].max(1) as f64;
        csv.push_str(&format!(
            "{:.6e},{:.10e},{:.10e}\n",
            (k as f64 + 0.5) * dx,
            vx[k] / c,
            txy[k] / c
        ));
    }
    let path = args.out.join("profile.csv");
    std::fs::write(&path, csv).map_err(|e| format!("{}: {e}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(())
}
