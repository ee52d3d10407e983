//! Small dense symmetric linear algebra on fixed-size arrays for the rheology fits
//! (Levenberg–Marquardt normal equations, NNLS passive-set subproblems). No allocation:
//! matrices are `[[f64; N]; N]`, of which the leading `n × n` block is used.
//!
//! Cholesky factorisation A = L Lᵀ (Golub & Van Loan, *Matrix Computations*, §4.2).

/// In-place Cholesky factorisation of the leading `n × n` block of the symmetric
/// matrix `a` (lower triangle read, `L` written to the lower triangle). `None` if the
/// block is not numerically positive definite.
pub(crate) fn cholesky<const N: usize>(a: &mut [[f64; N]; N], n: usize) -> Option<()> {
    debug_assert!(n <= N);
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if d.is_nan() || d <= 0.0 || d.is_infinite() {
            return None;
        }
        let d = libm::sqrt(d);
        a[j][j] = d;
        for i in (j + 1)..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / d;
        }
    }
    Some(())
}

/// Solves L Lᵀ x = b in place for a factor from [`cholesky`] (leading `n` entries).
pub(crate) fn cholesky_substitute<const N: usize>(l: &[[f64; N]; N], b: &mut [f64; N], n: usize) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * b[k];
        }
        b[i] = s / l[i][i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= l[k][i] * b[k];
        }
        b[i] = s / l[i][i];
    }
}

/// x = A⁻¹ b for the leading `n × n` block of a symmetric positive-definite `a`;
/// `None` if `a` is not positive definite.
pub(crate) fn solve_spd<const N: usize>(
    a: &[[f64; N]; N],
    b: &[f64; N],
    n: usize,
) -> Option<[f64; N]> {
    let mut l = *a;
    cholesky(&mut l, n)?;
    let mut x = *b;
    cholesky_substitute(&l, &mut x, n);
    Some(x)
}

/// A⁻¹ of the leading `n × n` block of a symmetric positive-definite `a` (zeros
/// outside the block); `None` if `a` is not positive definite.
pub(crate) fn inverse_spd<const N: usize>(a: &[[f64; N]; N], n: usize) -> Option<[[f64; N]; N]> {
    let mut l = *a;
    cholesky(&mut l, n)?;
    let mut inv = [[0.0; N]; N];
    for j in 0..n {
        let mut e = [0.0; N];
        e[j] = 1.0;
        cholesky_substitute(&l, &mut e, n);
        for i in 0..n {
            inv[i][j] = e[i];
        }
    }
    Some(inv)
}

/// Non-negative least squares in normal-equation form: minimises ½xᵀQx − cᵀx subject
/// to x ≥ 0 over the leading `n` variables (Q = AᵀWA, c = AᵀWb of a least-squares
/// problem ‖A x − b‖²_W). Lawson & Hanson, *Solving Least Squares Problems* (1974),
/// ch. 23, algorithm NNLS, with the passive-set subproblems solved by Cholesky.
/// Returns the solution and the number of outer iterations.
pub(crate) fn nnls<const N: usize>(q: &[[f64; N]; N], c: &[f64; N], n: usize) -> ([f64; N], usize) {
    let mut x = [0.0; N];
    let mut passive = [false; N];
    let scale = (0..n).fold(0.0_f64, |m, k| m.max(c[k].abs()));
    let tol = 1e-13 * scale.max(f64::MIN_POSITIVE);
    let mut outer = 0;
    while outer < 3 * N {
        outer += 1;
        // Negative gradient w = c − Qx; the most promising inactive variable enters.
        let mut t = None;
        let mut wmax = tol;
        for j in 0..n {
            if passive[j] {
                continue;
            }
            let mut w = c[j];
            for k in 0..n {
                w -= q[j][k] * x[k];
            }
            if w > wmax {
                wmax = w;
                t = Some(j);
            }
        }
        let Some(t) = t else { break };
        passive[t] = true;
        for _inner in 0..3 * N {
            // Unconstrained solve on the passive set.
            let mut idx = [0usize; N];
            let mut np = 0;
            for j in 0..n {
                if passive[j] {
                    idx[np] = j;
                    np += 1;
                }
            }
            let mut qp = [[0.0; N]; N];
            let mut cp = [0.0; N];
            for a in 0..np {
                cp[a] = c[idx[a]];
                for b in 0..np {
                    qp[a][b] = q[idx[a]][idx[b]];
                }
            }
            let Some(s) = solve_spd(&qp, &cp, np) else {
                // Numerically dependent column: keep the last feasible x and stop.
                return (x, outer);
            };
            if (0..np).all(|a| s[a] > 0.0) {
                x = [0.0; N];
                for a in 0..np {
                    x[idx[a]] = s[a];
                }
                break;
            }
            // Step from x toward s until the first passive variable hits zero.
            let mut alpha = 1.0_f64;
            for a in 0..np {
                let j = idx[a];
                if s[a] <= 0.0 {
                    alpha = alpha.min(x[j] / (x[j] - s[a]));
                }
            }
            for a in 0..np {
                let j = idx[a];
                x[j] += alpha * (s[a] - x[j]);
                if x[j] <= 1e-300 || (s[a] <= 0.0 && x[j] <= 1e-14 * scale) {
                    x[j] = 0.0;
                    passive[j] = false;
                }
            }
        }
    }
    (x, outer)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_and_inverts_a_known_spd_matrix() {
        // A = [[4, 2, 0], [2, 5, 1], [0, 1, 3]], b = A·[1, −2, 3] = [0, −5, 7].
        let a = [[4.0, 2.0, 0.0], [2.0, 5.0, 1.0], [0.0, 1.0, 3.0]];
        let x = solve_spd(&a, &[0.0, -5.0, 7.0], 3).unwrap();
        for (xi, ei) in x.iter().zip([1.0, -2.0, 3.0]) {
            assert!((xi - ei).abs() < 1e-14);
        }
        let inv = inverse_spd(&a, 3).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let p: f64 = (0..3).map(|k| a[i][k] * inv[k][j]).sum();
                assert!((p - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
        assert!(solve_spd(&[[1.0, 2.0], [2.0, 1.0]], &[1.0, 1.0], 2).is_none());
    }

    #[test]
    fn nnls_matches_a_hand_solved_problem() {
        // min ‖A x − b‖² with A = I₂, b = (1, −1), x ≥ 0: solution (1, 0) (the negative
        // component is clipped, the problem being separable).
        let q = [[1.0, 0.0], [0.0, 1.0]];
        let (x, _) = nnls(&q, &[1.0, -1.0], 2);
        assert_eq!(x, [1.0, 0.0]);
        // Coupled: A = [[1, 1], [0, 1]], b = (2, −1). Unconstrained x = (3, −1); with
        // x₂ = 0 the best x₁ minimises (x₁ − 2)² + 1 → x = (2, 0).
        let q = [[1.0, 1.0], [1.0, 2.0]];
        let c = [2.0, 2.0 - 1.0];
        let (x, _) = nnls(&q, &c, 2);
        assert!((x[0] - 2.0).abs() < 1e-14 && x[1] == 0.0);
    }
}
