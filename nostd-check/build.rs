fn main() {
    // No C runtime start files: `_start` is ours. rustc already passes -nodefaultlibs,
    // so no libc either (memcpy and friends come from compiler_builtins).
    println!("cargo:rustc-link-arg-bins=-nostartfiles");
}
