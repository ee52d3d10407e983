//! Builds every C test program in `ffi-tests/` with the system C compiler against the
//! committed header `include/lhmm.h` and the static library cargo built for this test run
//! (`target/<profile>/liblhmm.a`), runs it, and requires exit status 0. The binaries are
//! left in `target/ffi-tests/bin/`, where `.ci/run` runs them again under valgrind.
#![cfg(all(target_os = "linux", target_arch = "x86_64"))]

use std::path::{Path, PathBuf};
use std::process::Command;

/// Native libraries the Rust static library needs (`cargo rustc -- --print
/// native-static-libs` on x86_64 Linux).
const NATIVE_LIBS: &[&str] = &[
    "-lgcc_s",
    "-lutil",
    "-lrt",
    "-lpthread",
    "-lm",
    "-ldl",
    "-lc",
];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The directory holding `liblhmm.a`: the profile directory of this test executable
/// (`target/release/deps/ffi_c-*` → `target/release`), where cargo writes the library's
/// `staticlib` artefact before it builds the integration tests. If it is missing (another
/// build tool), the library is built into `target/ffi` first.
fn lib_dir() -> PathBuf {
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
fn bin_dir(lib: &Path) -> PathBuf {
    let dir = lib.parent().expect("target/").join("ffi-tests/bin");
    std::fs::create_dir_all(&dir).expect("create target/ffi-tests/bin");
    dir
}

/// Compiles `source` (C, or C++ for `.cpp`) against the header and the static library.
fn build(source: &Path, out: &Path, lib: &Path) {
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

/// Builds and runs `ffi-tests/<name>`, requiring exit status 0.
fn run_c_test(name: &str) {
    let lib = lib_dir();
    let source = root().join("ffi-tests").join(name);
    let stem = source.file_stem().unwrap().to_str().unwrap().to_owned();
    let exe = bin_dir(&lib).join(&stem);
    build(&source, &exe, &lib);
    let out = Command::new(&exe).output().expect("run the C test");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "{stem} failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
}

macro_rules! c_tests {
    ($($test:ident => $file:literal),* $(,)?) => {
        $(#[test] fn $test() { run_c_test($file); })*
        /// Every C test file is listed above (none is silently skipped).
        #[test]
        fn every_c_test_file_is_run() {
            let listed = [$($file),*];
            for entry in std::fs::read_dir(root().join("ffi-tests")).unwrap() {
                let name = entry.unwrap().file_name().into_string().unwrap();
                if name.starts_with("test_") {
                    assert!(listed.contains(&name.as_str()), "{name} is not run by tests/ffi_c.rs");
                }
            }
        }
    };
}

c_tests! {
    c_status => "test_status.c",
    c_carreau_yasuda => "test_carreau_yasuda.c",
    c_closure => "test_closure.c",
    c_closure_caller_memory => "test_closure_caller_memory.c",
    c_sph => "test_sph.c",
    cxx_header_and_link => "test_cxx.cpp",
}

/// Every function declared in `include/lhmm.h` is called by at least one C test.
#[test]
fn every_exported_function_has_a_c_test() {
    let header = std::fs::read_to_string(root().join("include/lhmm.h")).unwrap();
    let mut tests = String::new();
    for entry in std::fs::read_dir(root().join("ffi-tests")).unwrap() {
        let path = entry.unwrap().path();
        if path
            .file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .starts_with("test_")
        {
            tests.push_str(&std::fs::read_to_string(path).unwrap());
        }
    }
    let mut functions = Vec::new();
    for line in header
        .lines()
        .filter(|l| !l.starts_with(' ') && !l.starts_with('#'))
    {
        if let Some(open) = line.find('(') {
            let name = line[..open].rsplit([' ', '*']).next().unwrap_or("");
            if name.starts_with("lhmm_") {
                functions.push(name.to_owned());
            }
        }
    }
    assert!(functions.len() >= 3, "no functions found in the header");
    let untested: Vec<_> = functions
        .iter()
        .filter(|f| !tests.contains(&format!("{f}(")))
        .collect();
    assert!(
        untested.is_empty(),
        "exported functions without a C test: {untested:?}"
    );
}
