//! Freestanding proof that the lhmm core needs neither std nor an allocator.
//! Exit code 0 means every check passed; each failing check has its own code.
#![no_std]
#![no_main]

use lhmm::tensor::{mat3_from_rows, SymMat3};

core::arch::global_asm!(
    ".globl _start",
    "_start:",
    "xor rbp, rbp",
    "and rsp, -16",
    "call {entry}",
    "ud2",
    entry = sym entry,
);

fn exit(code: i32) -> ! {
    // SAFETY: the Linux x86_64 `exit_group` system call takes one integer argument and
    // does not return.
    unsafe {
        core::arch::asm!("syscall", in("rax") 231, in("rdi") code, options(noreturn));
    }
}

// The precompiled `core` references the unwinding personality even under
// panic = "abort"; nothing unwinds here, so an empty one satisfies the linker.
#[no_mangle]
extern "C" fn rust_eh_personality() {}

// The panic handler is the core's own (lhmm provides one without `std`).

extern "C" fn entry() -> ! {
    exit(run())
}

fn run() -> i32 {
    // Tensor algebra of the core (glam + libm, no std).
    let l = mat3_from_rows([[0.0, 1.0, 0.0], [0.0; 3], [0.0; 3]]);
    let d = SymMat3::sym(&l);
    if (d.xy - 0.5).abs() > 1e-15 {
        return 1;
    }
    0
}
