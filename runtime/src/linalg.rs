//! Small dense linear algebra on row-major slices, allocation-free.
//!
//! The systems of a step are small (f ≲ 30 coordinates, b_c ≲ 10
//! constraints) and solved every millisecond, so a plain in-place Cholesky
//! on preallocated buffers beats anything general: no allocation, no
//! pivoting decisions, and a definite failure (not a NaN) when the matrix
//! is not positive definite.

/// The matrix handed to [`cholesky_in_place`] is not (numerically) positive
/// definite: the pivot of row `row` was `pivot` ≤ 0 or not finite.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct NotPositiveDefinite {
    pub row: usize,
    pub pivot: f64,
}

/// Replaces the lower triangle of the symmetric `n×n` matrix `a` (row-major)
/// by its Cholesky factor L with `a = L Lᵀ`. The strict upper triangle is
/// left as it was and never read afterwards.
pub fn cholesky_in_place(a: &mut [f64], n: usize) -> Result<(), NotPositiveDefinite> {
    debug_assert!(a.len() >= n * n);
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if !(d > 0.0) || !d.is_finite() {
            return Err(NotPositiveDefinite { row: j, pivot: d });
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place (`b` becomes `x`) with the factor from
/// [`cholesky_in_place`].
pub fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    debug_assert!(b.len() >= n);
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// The matrix handed to [`lu_in_place`] is singular: no usable pivot in
/// column `column`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Singular {
    pub column: usize,
}

/// LU factorisation with partial pivoting of the general `n×n` matrix `a`
/// (row-major), in place: afterwards `a` holds L (unit lower, below the
/// diagonal) and U, and `pivots[k]` the row swapped into row k.
pub fn lu_in_place(a: &mut [f64], n: usize, pivots: &mut [usize]) -> Result<(), Singular> {
    debug_assert!(a.len() >= n * n && pivots.len() >= n);
    let scale = a[..n * n].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for k in 0..n {
        let (mut p, mut best) = (k, a[k * n + k].abs());
        for i in k + 1..n {
            if a[i * n + k].abs() > best {
                (p, best) = (i, a[i * n + k].abs());
            }
        }
        if !(best > f64::EPSILON * scale * n as f64) || !best.is_finite() {
            return Err(Singular { column: k });
        }
        pivots[k] = p;
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
        }
        let d = a[k * n + k];
        for i in k + 1..n {
            let l = a[i * n + k] / d;
            a[i * n + k] = l;
            for j in k + 1..n {
                a[i * n + j] -= l * a[k * n + j];
            }
        }
    }
    Ok(())
}

/// Solves `A x = b` in place with the factors from [`lu_in_place`].
pub fn lu_solve(lu: &[f64], n: usize, pivots: &[usize], b: &mut [f64]) {
    for k in 0..n {
        b.swap(k, pivots[k]);
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= lu[i * n + k] * b[k];
        }
        b[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= lu[i * n + k] * b[k];
        }
        b[i] = s / lu[i * n + i];
    }
}

/// `y = A x` for a row-major `rows×cols` matrix.
pub fn mat_vec(a: &[f64], rows: usize, cols: usize, x: &[f64], y: &mut [f64]) {
    for i in 0..rows {
        y[i] = (0..cols).map(|k| a[i * cols + k] * x[k]).sum();
    }
}

/// `y = Aᵀ x` for a row-major `rows×cols` matrix (`y` has `cols` entries).
pub fn mat_t_vec(a: &[f64], rows: usize, cols: usize, x: &[f64], y: &mut [f64]) {
    for j in 0..cols {
        y[j] = (0..rows).map(|i| a[i * cols + j] * x[i]).sum();
    }
}

/// Euclidean norm.
pub fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_hand_checked_system() {
        // A = [[4, 2], [2, 3]], b = [2, 1] → x = [0.5, 0].
        let mut a = [4.0, 2.0, 2.0, 3.0];
        cholesky_in_place(&mut a, 2).unwrap();
        assert_eq!(a[0], 2.0);
        assert_eq!(a[2], 1.0);
        assert!((a[3] - 2f64.sqrt()).abs() < 1e-15);
        let mut b = [2.0, 1.0];
        cholesky_solve(&a, 2, &mut b);
        assert!((b[0] - 0.5).abs() < 1e-15 && b[1].abs() < 1e-15);
    }

    #[test]
    fn random_spd_systems_are_solved_to_round_off() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in 1..12 {
            let b: Vec<f64> = (0..n * n).map(|_| rnd()).collect();
            // A = B Bᵀ + n I is well conditioned and SPD.
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] = (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum::<f64>()
                        + if i == j { n as f64 } else { 0.0 };
                }
            }
            let x: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let mut rhs = vec![0.0; n];
            mat_vec(&a, n, n, &x, &mut rhs);
            let mut l = a.clone();
            cholesky_in_place(&mut l, n).unwrap();
            cholesky_solve(&l, n, &mut rhs);
            for i in 0..n {
                assert!(
                    (rhs[i] - x[i]).abs() < 1e-12,
                    "n={n}: {} vs {}",
                    rhs[i],
                    x[i]
                );
            }
        }
    }

    #[test]
    fn indefinite_and_nan_matrices_are_rejected() {
        let mut a = [1.0, 2.0, 2.0, 1.0];
        assert_eq!(
            cholesky_in_place(&mut a, 2),
            Err(NotPositiveDefinite {
                row: 1,
                pivot: -3.0
            })
        );
        let mut a = [f64::NAN];
        assert!(cholesky_in_place(&mut a, 1).is_err());
    }

    #[test]
    fn lu_solves_general_systems_and_detects_singular_ones() {
        // Needs a row swap: the (0, 0) entry is zero.
        let mut a = [0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 2.0, 0.0, 3.0];
        let x = [1.0, -2.0, 0.5];
        let mut b = [0.0; 3];
        mat_vec(&a, 3, 3, &x, &mut b);
        let mut p = [0; 3];
        lu_in_place(&mut a, 3, &mut p).unwrap();
        lu_solve(&a, 3, &p, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-15, "{b:?}");
        }
        let mut s = [1.0, 2.0, 2.0, 4.0];
        assert_eq!(lu_in_place(&mut s, 2, &mut p), Err(Singular { column: 1 }));
    }

    #[test]
    fn transposed_products() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]; // 2×3
        let mut y = [0.0; 3];
        mat_t_vec(&a, 2, 3, &[1.0, -1.0], &mut y);
        assert_eq!(y, [-3.0, -3.0, -3.0]);
        let mut z = [0.0; 2];
        mat_vec(&a, 2, 3, &[1.0, 0.0, -1.0], &mut z);
        assert_eq!(z, [-2.0, -2.0]);
        assert_eq!(norm(&[3.0, 4.0]), 5.0);
    }
}
