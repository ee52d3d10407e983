fn main() {
    // No C runtime start files: `_start` is ours. rustc already passes -nodefaultlibs,
    // so no libc either (main.rs provides memcpy, memmove, memset, memcmp, bcmp).
    println!("cargo:rustc-link-arg-bins=-nostartfiles");
}
