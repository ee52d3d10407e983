"""Writes a LAMMPS data file of a 2D monodisperse bead-spring melt (docs/design.md §9):
number density 4 per r_c^2 in an L x L box, chains of N beads as 2D random walks of step
0.5 (below R0 = 1.5), atom ids chain-consecutive (chain c holds ids c N + 1 .. c N + N), with image flags
so that the chains are whole in unwrapped coordinates.
Usage: python3 make_melt2d.py L N SEED OUT [STEP]  (STEP: walk step, default 0.5; prints
beads and chains)."""
import math
import random
import sys

L, N, seed, out = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
step = float(sys.argv[5]) if len(sys.argv) > 5 else 0.5
nb = int(4.0 * L * L) // N * N
nc = nb // N
random.seed(seed)
atoms, bonds = [], []
for c in range(nc):
    x, y = random.random() * L, random.random() * L
    for k in range(N):
        if k > 0:
            phi = random.random() * 2.0 * math.pi
            x, y = x + step * math.cos(phi), y + step * math.sin(phi)
        atoms.append((len(atoms) + 1, c + 1, 1, x % L, y % L, 0.0, math.floor(x / L), math.floor(y / L), 0))
        if k > 0:
            bonds.append((len(bonds) + 1, 1, len(atoms) - 1, len(atoms)))
with open(out, "w") as f:
    f.write(f"2D melt N={N}\n\n{nb} atoms\n{len(bonds)} bonds\n1 atom types\n1 bond types\n\n")
    f.write(f"0 {L} xlo xhi\n0 {L} ylo yhi\n-0.5 0.5 zlo zhi\n0 0 0 xy xz yz\n\nMasses\n\n1 1.0\n\nAtoms # bond\n\n")
    for a in atoms:
        f.write("%d %d %d %.6f %.6f %.6f %d %d %d\n" % a)
    f.write("\nBonds\n\n")
    for b in bonds:
        f.write("%d %d %d %d\n" % b)
print(nb, nc)
