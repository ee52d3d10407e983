//! Shared by the C-ABI integration tests: where the static library is, and how C
//! sources are compiled and linked against it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// Native libraries the Rust static library needs (`cargo rustc -- --print
/// native-static-libs` on x86_64 Linux).
pub const NATIVE_LIBS: &[&str] = &[
    "-lgcc_s",
    "-lutil",
    "-lrt",
    "-lpthread",
    "-lm",
    "-ldl",
    "-lc",
];

pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The directory holding `liblhmm.a`: the profile directory of this test executable
/// (`target/release/deps/ffi_c-*` → `target/release`), where cargo writes the library's
/// `staticlib` artefact before it builds the integration tests. If it is missing (another
/// build tool), the library is built into `target/ffi` first.
pub fn lib_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>");
    if profile_dir.join("liblhmm.a").is_file() {
        return profile_dir.to_path_buf();
    }
    let target = root().join("target/ffi");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["build", "--release", "--lib", "--manifest-path"])
        .arg(root().join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&target)
        .output()
        .expect("run cargo");
    assert!(
        out.status.success(),
        "building liblhmm.a failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    target.join("release")
}

/// `target/ffi-tests/bin`, next to the profile directories.
pub fn bin_dir(lib: &Path) -> PathBuf {
    let dir = lib.parent().expect("target/").join("ffi-tests/bin");
    std::fs::create_dir_all(&dir).expect("create target/ffi-tests/bin");
    dir
}

/// Compiles `source` (C, or C++ for `.cpp`) against the header and the static library.
pub fn build(source: &Path, out: &Path, lib: &Path) {
    let cpp = source.extension().is_some_and(|e| e == "cpp");
    let compiler = if cpp {
        std::env::var("CXX").unwrap_or_else(|_| "c++".into())
    } else {
        std::env::var("CC").unwrap_or_else(|_| "cc".into())
    };
    let std_flag = if cpp { "-std=c++11" } else { "-std=c11" };
    let output = Command::new(&compiler)
        .args([
            std_flag,
            "-O1",
            "-g",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
        ])
        .arg("-I")
        .arg(root().join("include"))
        .arg("-I")
        .arg(root().join("ffi-tests"))
        .arg(source)
        .arg("-o")
        .arg(out)
        .arg(lib.join("liblhmm.a"))
        .args(NATIVE_LIBS)
        .output()
        .unwrap_or_else(|e| panic!("cannot run the C compiler `{compiler}`: {e}"));
    assert!(
        output.status.success(),
        "compiling {} failed:\n{}",
        source.display(),
        String::from_utf8_lossy(&output.stderr)
    );
}
