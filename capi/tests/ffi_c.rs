//! Builds every C test program in `ffi-tests/` with the system C compiler against the
//! committed header `include/lhmm.h` and the static library cargo built for this test run
//! (`target/<profile>/liblhmm.a`), runs it, and requires exit status 0. The binaries are
//! left in `target/ffi-tests/bin/`, where `.ci/run` runs them again under valgrind.
#![cfg(all(target_os = "linux", target_arch = "x86_64"))]

mod ffi_support;

use ffi_support::{bin_dir, build, lib_dir, root};
use std::process::Command;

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
                    assert!(listed.contains(&name.as_str()), "{name} is not run by capi/tests/ffi_c.rs");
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
    c_closure_micro_dpd => "test_closure_micro_dpd.c",
    c_closure_micro_dpd_2d => "test_closure_micro_dpd_2d.c",
    c_closure_create_at => "test_closure_create_at.c",
    c_last_error => "test_last_error.c",
    c_sph => "test_sph.c",
    c_dpd => "test_dpd.c",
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

/// The shared library works too: `test_status.c` linked against `liblhmm.so` (rpath).
#[test]
fn c_status_with_the_shared_library() {
    let lib = lib_dir();
    let so = lib.join("liblhmm.so");
    assert!(so.is_file(), "{} missing", so.display());
    let exe = bin_dir(&lib).join("shared_test_status");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(&cc)
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I"])
        .arg(root().join("include"))
        .arg("-I")
        .arg(root().join("ffi-tests"))
        .arg(root().join("ffi-tests/test_status.c"))
        .arg("-o")
        .arg(&exe)
        .arg(format!("-L{}", lib.display()))
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .arg("-llhmm")
        .output()
        .expect("run the C compiler");
    assert!(
        out.status.success(),
        "linking against liblhmm.so failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The rpath, not cargo's LD_LIBRARY_PATH (which lists target/release, where a
    // library of another build may lie), must find the library.
    let run = Command::new(&exe)
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .expect("run");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}
