#!/usr/bin/env bash
# Instructions per bead-step of a `dpd_speed` mode, robust to the load of a shared
# machine: callgrind counts the instructions of two run lengths and the difference is
# divided by the bead-steps it adds, so the set-up (melt building, equilibration)
# cancels. Usage:
#   benches/instructions.sh BEADSTEPS_PER_UNIT SHORT LONG dpd_speed-args... (@ = the length)
# e.g. the small boxes (4 x 2 992 beads x K = 10 per cycle = 119 680 bead-steps a cycle):
#   benches/instructions.sh 119680 5 10 --simd 1 small 10 @ 1
# Prints "Ir/bead-step = ..." and both totals. Needs valgrind; builds the example first,
# or measures the binary DPD_SPEED=path (e.g. a copy of an older build, for before/after).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
per="$1" short="$2" long="$3"; shift 3
src="${DPD_SPEED:-}"
if [ -z "$src" ]; then
  (cd "$root" && cargo build --release --example dpd_speed >&2)
  src="$root/target/release/examples/dpd_speed"
fi
# A private copy, so that a rebuild during the (slow) callgrind runs cannot mix binaries.
bin="$(mktemp)"
trap 'rm -f "$bin"' EXIT
cp "$src" "$bin" && chmod +x "$bin"
count() {
  local args=() a
  for a in "$@"; do args+=("${a//@/$len}"); done
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" "${args[@]}" 2>&1 >/dev/null \
    | sed -nE 's/.*Collected : ([0-9]+).*/\1/p'
}
len="$short"; a="$(count "$@")"
len="$long"; b="$(count "$@")"
if [ -z "$a" ] || [ -z "$b" ]; then echo "callgrind gave no count" >&2; exit 1; fi
python3 -c "
a, b, per, s, l = $a, $b, $per, $short, $long
print(f'Ir: {a} (length {s}), {b} (length {l}); Ir/bead-step = {(b - a) / (per * (l - s)):.1f}')"
