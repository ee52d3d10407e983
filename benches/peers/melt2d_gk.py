"""Green-Kubo viscosity, bond length and end-to-end distance of 2D melt runs of
`in.melt2d` (rate 0), as lhmm's rheometer computes them (docs/design.md §4):
G(t) = A/(2 k_BT) [C_xy(t) + C_N(t)/4], N = sigma_xx - sigma_yy (the two independent shear
components of a 2D box). As the rheometer's multiple-tau correlator does, G is averaged over
log-spaced windows (16 per decade) before the noise cut: t_cut is the first window whose
seed-mean G falls below twice its standard error (the spread of the 2 x seeds single-
component estimates A/kT C_xy and A/(4kT) C_N over sqrt(2 seeds)); eta0 = integral of G
up to t_cut, mean +- standard error over the seeds.
Usage: python melt2d_gk.py L KT RUN_DIR...  (each RUN_DIR holds ts.txt and conf.txt)."""
import sys

import numpy as np

L, kt, dirs = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3:]
area, dt_s, t_max = L * L, 0.025, 300.0


def acf(x, nmax):
    x = x - x.mean()
    n = len(x)
    f = np.fft.rfft(x, 2 * n)
    c = np.fft.irfft(f * np.conj(f))[:nmax]
    return c / (n - np.arange(nmax))


gs, single, bl, ree2, press = [], [], [], [], []
for d in dirs:
    ts = np.loadtxt(f"{d}/ts.txt")
    pxy, pxx, pyy = ts[:, 1], ts[:, 2], ts[:, 3]
    bl.append(ts[:, 4].mean())
    nmax = min(int(t_max / dt_s), len(pxy) // 4)
    cxy, cn = area / kt * acf(pxy, nmax), area / (4 * kt) * acf(pxx - pyy, nmax)
    gs.append(0.5 * (cxy + cn))
    single += [cxy, cn]
    press.append(0.5 * (pxx + pyy).mean())
    # conf.txt: frames of "id mol xu yu" sorted by id; chains are id-consecutive.
    rows, frame, r2 = open(f"{d}/conf.txt").read().split("ITEM: TIMESTEP")[1:], None, []
    for fr in rows[len(rows) // 5 :]:
        lines = fr.split("ITEM: ATOMS id mol xu yu")[1].split()
        a = np.array(lines, dtype=float).reshape(-1, 4)
        mol = a[:, 1].astype(int)
        first = np.r_[True, mol[1:] != mol[:-1]]
        last = np.r_[mol[1:] != mol[:-1], True]
        e = a[last, 2:] - a[first, 2:]
        r2.append((e * e).sum(axis=1).mean())
    ree2.append(np.mean(r2))
g = np.array(gs)
m = min(len(x) for x in g)
g = np.array([x[:m] for x in g])
t = np.arange(m) * dt_s
r = len(dirs)
gm, ge = g.mean(axis=0), g.std(axis=0, ddof=1) / np.sqrt(r)
sg = np.array([x[:m] for x in single])
edges = np.unique(np.round(np.logspace(0, np.log10(m - 1), int(16 * np.log10(m - 1)))).astype(int))
cut = m - 1
for lo, hi in zip(edges[:-1], edges[1:]):
    w = sg[:, lo:hi].mean(axis=1)
    if w.mean() < 2 * w.std(ddof=1) / np.sqrt(len(w)):
        cut = lo
        break
per_seed = np.array([np.trapezoid(x[: cut + 1], t[: cut + 1]) for x in g])


def se(x):
    return np.std(x, ddof=1) / np.sqrt(len(x))


print(f"seeds {r}, samples/seed {len(np.loadtxt(dirs[0] + '/ts.txt'))}, G(0) = {gm[0]:.2f}")
print(f"eta0_GK = {per_seed.mean():.3f} +- {se(per_seed):.3f}  (t_cut = {t[cut]:.2f})")
for tc in (5.0, 10.0, 20.0, 50.0, 100.0):
    k = int(tc / dt_s)
    if k < m:
        v = np.array([np.trapezoid(x[: k + 1], t[: k + 1]) for x in g])
        print(f"  integral to t = {tc:6.1f}: {v.mean():.3f} +- {se(v):.3f}")
# terminal time: the G-weighted mean time of the resolved part, tau_w = int t G / int G
tw = np.array([np.trapezoid(t[: cut + 1] * x[: cut + 1], t[: cut + 1]) for x in g]) / per_seed
print(f"tau_w = int t G dt / int G dt = {tw.mean():.2f} +- {se(tw):.2f}")
print(f"pressure = {np.mean(press):.3f} +- {se(np.array(press)):.3f}")
print(f"bond length = {np.mean(bl):.4f} +- {se(np.array(bl)):.4f}")
print(f"R_ee = sqrt<R^2> = {np.sqrt(np.mean(ree2)):.3f}  (<R^2> = {np.mean(ree2):.3f} +- {se(np.array(ree2)):.3f})")
