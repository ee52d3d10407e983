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
}
