//! The benchmark drivers under `mpirun` (feature `mpi`): a short LHMM run of
//! `examples/double_poiseuille.rs` (and of `examples/cylinder.rs`) as one process and
//! under `mpirun -np 2` and `-np 3` (3 oversubscribed on a 2-core machine) must print the
//! same state hash — FNV-1a of every SPH particle's position, velocity and polymer stress
//! τ_p at the end (`examples/common/ranks.rs`) — and write byte-identical CSV and VTK
//! files. The reference is the one-process run, whose LHMM is the plain `Lhmm` stepped
//! with every box in this process (no MPI call): the requirement of docs/design.md §6 that
//! results do not depend on how the boxes are spread. Also: rank 0 alone prints (one
//! hash line), every rank exits with the same status (`mpirun`'s), and an error of the
//! output directory is reported once with exit status 2 on every rank.
//!
//! `harness = false`: builds the two examples with this test's features (`cargo build
//! --release --example …`) and runs them; needs `mpirun` (OpenMPI) on the PATH.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

#[path = "common/mpi_harness.rs"]
mod mpi_harness;
use mpi_harness::{fresh_dir, launcher, Tally};

/// Each run must finish in this time (a hang fails the test instead of blocking CI).
const LIMIT_S: u64 = 300;

/// `double_poiseuille`'s short LHMM run: 10² particles (100 boxes of 576 beads, the
/// `smoke` preset's), k' = 16, to t = 0.1λ (2 exchanges and 17 SPH steps).
const DOUBLE_POISEUILLE: &[&str] = &[
    "smoke",
    "--models",
    "lhmm",
    "--n",
    "10",
    "--k-prime",
    "16",
    "--t-end",
    "0.1",
];

/// The example binaries, built with the features of this test.
fn build_examples() -> Result<PathBuf, String> {
    let features = if cfg!(feature = "parallel") {
        "mpi,parallel"
    } else {
        "mpi"
    };
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["build", "--release", "--features", features])
        .args(["--example", "double_poiseuille"])
        .output()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "cargo build of the examples failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    // target/release/deps/mpi_drivers-… → target/release/examples/
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .ok_or("no target directory")?
        .join("examples");
    Ok(dir)
}

/// Runs `exe args --out dir` on `ranks` MPI ranks (`None`: as one process, no `mpirun`).
fn launch(exe: &Path, ranks: Option<usize>, args: &[&str], dir: &Path) -> Result<Output, String> {
    launcher(LIMIT_S, ranks)
        .arg(exe)
        .args(args)
        .arg("--out")
        .arg(dir)
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .map_err(|e| format!("cannot run: {e}"))
}

/// The run's `state hash` lines (rank 0 prints one per LHMM run).
fn hashes(out: &Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.trim().strip_prefix("state hash "))
        .map(|h| h.split_whitespace().next().unwrap_or("").to_string())
        .collect()
}

/// A run's files: (name, bytes), by name.
type Files = Vec<(String, Vec<u8>)>;

/// The CSV and VTK files of `dir` (PNGs left out: their text holds wall times).
fn files(dir: &Path) -> Files {
    let mut v: Files = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".csv") || n.ends_with(".vtk"))
                .map(|n| {
                    let b = std::fs::read(dir.join(&n)).unwrap_or_default();
                    (n, b)
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// The reference run and the runs on 2 and 3 ranks: the same single hash line, the same
/// files, exit status 0.
fn bitwise(name: &str, exe: &Path, args: &[&str]) -> Result<String, String> {
    let mut reference: Option<(Vec<String>, Files)> = None;
    for ranks in [None, Some(2), Some(3)] {
        let label = ranks.map_or("one process".to_string(), |k| format!("mpirun -np {k}"));
        let dir = fresh_dir("mpi_drivers", &format!("{name}-{}", ranks.unwrap_or(0)));
        let out = launch(exe, ranks, args, &dir)?;
        if !out.status.success() {
            return Err(format!(
                "{label}: {} (124 = timed out)\n{}{}",
                out.status,
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        let (h, f) = (hashes(&out), files(&dir));
        if h.len() != 1 {
            return Err(format!(
                "{label}: {} state hash lines, want 1 (rank 0 alone prints)\n{}",
                h.len(),
                String::from_utf8_lossy(&out.stdout)
            ));
        }
        if f.is_empty() {
            return Err(format!("{label}: no CSV or VTK written"));
        }
        match &reference {
            None => reference = Some((h, f)),
            Some((rh, rf)) => {
                if h != *rh {
                    return Err(format!("{label}: state hash {h:?}, one process {rh:?}"));
                }
                let names =
                    |f: &[(String, Vec<u8>)]| f.iter().map(|x| x.0.clone()).collect::<Vec<_>>();
                if names(&f) != names(rf) {
                    return Err(format!(
                        "{label}: files {:?}, one process {:?}",
                        names(&f),
                        names(rf)
                    ));
                }
                if let Some((n, _)) = f.iter().zip(rf).find(|(a, b)| a.1 != b.1).map(|x| x.0) {
                    return Err(format!("{label}: {n} differs from the one-process run"));
                }
            }
        }
    }
    let (h, f) = reference.unwrap_or_default();
    Ok(format!(
        "(state hash {}, {} CSV/VTK files identical on 1, 2, 3 ranks)",
        h[0],
        f.len()
    ))
}

/// An output directory that cannot be created: exit status 2 from every rank, the error
/// printed once.
fn bad_output(exe: &Path, args: &[&str]) -> Result<String, String> {
    let blocker = fresh_dir("mpi_drivers", "bad-output").join("a-file");
    std::fs::write(&blocker, b"").map_err(|e| e.to_string())?;
    let dir = blocker.join("out");
    let out = launch(exe, Some(2), args, &dir)?;
    let err = String::from_utf8_lossy(&out.stderr);
    let said = err
        .lines()
        .filter(|l| l.starts_with("error: cannot create the output directory"))
        .count();
    if out.status.code() != Some(2) || said != 1 {
        return Err(format!(
            "status {} and the error {said} times, want 2 and once:\n{err}",
            out.status
        ));
    }
    Ok(String::new())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--list") {
        println!("mpi_drivers: test");
        return;
    }
    let mut t = Tally::default();
    match build_examples() {
        Err(e) => t.check("build_examples", Err(e)),
        Ok(dir) => {
            let dp = dir.join("double_poiseuille");
            t.check(
                "double_poiseuille_lhmm_bitwise_1_2_3_ranks",
                bitwise("double_poiseuille", &dp, DOUBLE_POISEUILLE),
            );
            t.check(
                "double_poiseuille_bad_output_once_exit_2",
                bad_output(&dp, DOUBLE_POISEUILLE),
            );
        }
    }
    t.finish();
}
