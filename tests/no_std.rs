//! The no_std proof: builds and runs `nostd-check/`, a freestanding program (no std, no
//! allocator, panic = abort, no libc start files) linking the core without default
//! features. It fails to build if the core needs std or an allocator.
#![cfg(all(target_os = "linux", target_arch = "x86_64"))]

use std::process::Command;

#[test]
fn core_builds_and_runs_freestanding() {
    let root = env!("CARGO_MANIFEST_DIR");
    let target = format!("{root}/target/nostd-check");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["build", "--release", "--manifest-path"])
        .arg(format!("{root}/nostd-check/Cargo.toml"))
        .arg("--target-dir")
        .arg(&target)
        .env_remove("RUSTFLAGS")
        .output()
        .expect("run cargo");
    assert!(
        out.status.success(),
        "freestanding build failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let status = Command::new(format!("{target}/release/lhmm-nostd-check"))
        .status()
        .expect("run the freestanding program");
    assert_eq!(status.code(), Some(0), "a freestanding check failed");
}
