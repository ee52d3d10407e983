//! What the two self-launching MPI test programs (`tests/mpi_bitwise.rs`,
//! `tests/mpi_drivers.rs`, `harness = false`) share: the `mpirun` command line this
//! machine needs, a fresh output directory per case, and the tally printed in the form
//! of libtest's summary.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// `timeout limit_s mpirun --oversubscribe -np ranks` (or `timeout limit_s` alone for
/// `None`: one process without MPI), allowed to run as root: a hung rank fails the case
/// with status 124 instead of hanging the suite. `--oversubscribe` lets CI run 3 ranks
/// on 2 cores.
pub fn launcher(limit_s: u64, ranks: Option<usize>) -> Command {
    let mut cmd = Command::new("timeout");
    cmd.arg(limit_s.to_string());
    if let Some(k) = ranks {
        cmd.args(["mpirun", "--oversubscribe", "-np", &k.to_string()]);
    }
    cmd.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
    cmd
}

/// An empty directory `suite/name` under cargo's target tmpdir.
pub fn fresh_dir(suite: &str, name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(suite)
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

/// Passed and failed cases, printed as libtest prints them.
#[derive(Default)]
pub struct Tally {
    pub passed: usize,
    pub failed: usize,
}

impl Tally {
    /// Records case `name`: `Ok(note)` passed, `Err(why)` failed.
    pub fn check(&mut self, name: &str, r: Result<String, String>) {
        match r {
            Ok(note) => {
                self.passed += 1;
                println!("test {name} ... ok {note}");
            }
            Err(why) => {
                self.failed += 1;
                println!("test {name} ... FAILED\n{why}");
            }
        }
    }

    /// Prints the summary line; exits 1 if a case failed.
    pub fn finish(&self) {
        println!(
            "\ntest result: {}. {} passed; {} failed",
            if self.failed == 0 { "ok" } else { "FAILED" },
            self.passed,
            self.failed
        );
        if self.failed > 0 {
            std::process::exit(1);
        }
    }
}
