//! Eigenvalues of small dense real matrices, in a canonical order.
//!
//! The LAPACK route of `numpy.linalg.eigvals` (`dgeev`), written out for the small orders of this crate:
//!
//! 1. **Scaling** by a power of two, so that the largest entry has modulus in `[1, 2)`: exact, and it keeps
//!    `1e300·A` from overflowing in the norms of the reflectors (the eigenvalues are scaled back, exactly).
//! 2. **Balancing** (Parlett & Reinsch, *Numer. Math.* 13, 1969; LAPACK `dgebal` without permutations): a
//!    diagonal similarity `D⁻¹ A D` by powers of two that equalises row and column norms, so that badly scaled
//!    matrices keep their eigenvalues' accuracy.
//! 3. **Hessenberg reduction** by Householder reflections (nalgebra's `Hessenberg`).
//! 4. **Francis double-shift QR** with the deflation criterion of Ahues & Tisseur (LAPACK Working Note 122,
//!    1997) and *exceptional shifts* every ten iterations without a deflation (LAPACK `dlahqr`): the shifts
//!    that break the cycles in which the standard double shift stalls, as on repeated and defective spectra
//!    (`0.5·I`, Jordan blocks, nilpotent and companion matrices). Each converged 2x2 block is split into a
//!    real pair or an exact conjugate pair by its standardised Schur form (LAPACK `dlanv2`).
//!
//! The iteration count is bounded (`30·max(10, n)` sweeps per eigenvalue, LAPACK's limit), so a pathological
//! input returns an error instead of looping; none is known to reach it. Complex eigenvalues come out as exact
//! conjugate pairs.

use nalgebra::allocator::Allocator;
use nalgebra::{Complex, DMatrix, DefaultAllocator, Dim, Hessenberg, OMatrix};

use crate::error::{Error, Result};
use crate::numeric::pow2;

/// Eigenvalues of `m`, sorted by real part, then imaginary part (the order of `numpy.sort_complex`).
///
/// # Errors
/// [`Error::Numerical`] when `m` holds a non-finite entry (an overflow upstream), or, for no known input, when
/// the QR iteration exhausts its bound.
pub fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>> {
    let n = m.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    if !m.iter().all(|v| v.is_finite()) {
        return Err(Error::Numerical {
            detail: format!("a {n}x{n} matrix whose eigenvalues were needed overflowed to non-finite entries"),
        });
    }
    if n == 1 {
        return Ok(vec![Complex::new(m[(0, 0)], 0.0)]);
    }
    let amax = m.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    if amax == 0.0 {
        return Ok(vec![Complex::new(0.0, 0.0); n]);
    }
    // 2^e with 2^e <= amax < 2^(e+1): dividing by it is exact.
    let scale = pow2(amax.log2().floor() as i32);
    let mut a = m.map(|v| v / scale);
    balance(&mut a);
    let mut h = if n > 2 { Hessenberg::new(a).unpack_h() } else { a };
    let mut ev = hqr(&mut h).ok_or_else(|| Error::Numerical {
        detail: format!("the QR iteration for the eigenvalues of a {n}x{n} matrix did not converge"),
    })?;
    for z in ev.iter_mut() {
        *z *= scale;
    }
    sort(&mut ev);
    Ok(ev)
}

/// Diagonal balancing `A ← D⁻¹ A D` with `D` a diagonal of powers of two (LAPACK `dgebal`, job `'S'`, in its
/// 2-norm form of LAPACK 3.5 and later). Exact, so the spectrum is unchanged.
fn balance(a: &mut DMatrix<f64>) {
    let n = a.nrows();
    const FACTOR: f64 = 0.95;
    let sfmin1 = f64::MIN_POSITIVE / f64::EPSILON;
    let sfmax1 = 1.0 / sfmin1;
    let sfmin2 = sfmin1 * 2.0;
    let sfmax2 = 1.0 / sfmin2;
    let mut scale = vec![1.0f64; n];
    // LAPACK iterates until no row changes; every change lowers Σ(c + r) by 5 %, so this bound is never met.
    for _ in 0..1000 {
        let mut noconv = false;
        for i in 0..n {
            let mut c = a.column(i).norm();
            let mut r = a.row(i).norm();
            let mut ca = a.column(i).amax();
            let mut ra = a.row(i).amax();
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let mut g = r / 2.0;
            let mut f = 1.0f64;
            let s = c + r;
            while c < g && f.max(c).max(ca) < sfmax2 && r.min(g).min(ra) > sfmin2 {
                f *= 2.0;
                c *= 2.0;
                ca *= 2.0;
                r /= 2.0;
                g /= 2.0;
                ra /= 2.0;
            }
            g = c / 2.0;
            while g >= r && r.max(ra) < sfmax2 && f.min(c).min(g).min(ca) > sfmin2 {
                f /= 2.0;
                c /= 2.0;
                g /= 2.0;
                ca /= 2.0;
                r *= 2.0;
                ra *= 2.0;
            }
            if c + r >= FACTOR * s
                || (f < 1.0 && scale[i] < 1.0 && f * scale[i] <= sfmin1)
                || (f > 1.0 && scale[i] > 1.0 && scale[i] >= sfmax1 / f)
            {
                continue;
            }
            scale[i] *= f;
            noconv = true;
            // Row i divided by f, column i multiplied by f (powers of two: exact).
            for k in 0..n {
                a[(i, k)] /= f;
            }
            for k in 0..n {
                a[(k, i)] *= f;
            }
        }
        if !noconv {
            break;
        }
    }
}

/// `(β, τ, v)` of the Householder reflector `I - τ (1; v)(1; v)ᵀ` that maps `(α; x)` to `(β; 0)` (LAPACK
/// `dlarfg`, for `x` of length 1 or 2). Overwrites `x` with `v`.
fn reflector(alpha: f64, x: &mut [f64]) -> (f64, f64) {
    let xnorm = x.iter().fold(0.0f64, |s, v| s.hypot(*v));
    if xnorm == 0.0 {
        return (alpha, 0.0);
    }
    let beta = -alpha.hypot(xnorm).copysign(alpha);
    let tau = (beta - alpha) / beta;
    let s = 1.0 / (alpha - beta);
    for v in x.iter_mut() {
        *v *= s;
    }
    (beta, tau)
}

/// The eigenvalues of the 2x2 block `[[a, b], [c, d]]` from its standardised Schur form (LAPACK `dlanv2`):
/// `(rt1, rt2)`, a real pair or an exact conjugate pair.
fn eig2(mut a: f64, mut b: f64, mut c: f64, mut d: f64) -> (Complex<f64>, Complex<f64>) {
    const MULTPL: f64 = 4.0;
    let sign = |x: f64| 1.0f64.copysign(x);
    if c == 0.0 {
    } else if b == 0.0 {
        std::mem::swap(&mut a, &mut d);
        b = -c;
        c = 0.0;
    } else if a - d == 0.0 && sign(b) != sign(c) {
    } else {
        let temp = a - d;
        let mut p = 0.5 * temp;
        let bcmax = b.abs().max(c.abs());
        let bcmis = b.abs().min(c.abs()) * sign(b) * sign(c);
        let scale = p.abs().max(bcmax);
        let mut z = (p / scale) * p + (bcmax / scale) * bcmis;
        if z >= MULTPL * f64::EPSILON {
            // Real eigenvalues.
            z = p + (scale.sqrt() * z.sqrt()).copysign(p);
            a = d + z;
            d -= (bcmax / z) * bcmis;
            b -= c;
            c = 0.0;
        } else {
            // Complex or nearly equal real eigenvalues: make the diagonal entries equal.
            let sigma = b + c;
            let tau = sigma.hypot(temp);
            let cs = (0.5 * (1.0 + sigma.abs() / tau)).sqrt();
            let sn = -(p / (tau * cs)) * sign(sigma);
            let (aa, bb) = (a * cs + b * sn, -a * sn + b * cs);
            let (cc, dd) = (c * cs + d * sn, -c * sn + d * cs);
            a = aa * cs + cc * sn;
            b = bb * cs + dd * sn;
            c = -aa * sn + cc * cs;
            d = -bb * sn + dd * cs;
            let temp = 0.5 * (a + d);
            a = temp;
            d = temp;
            if c != 0.0 {
                if b != 0.0 {
                    if sign(b) == sign(c) {
                        // Real eigenvalues after all.
                        let sab = b.abs().sqrt();
                        let sac = c.abs().sqrt();
                        p = (sab * sac).copysign(c);
                        a = temp + p;
                        d = temp - p;
                        b -= c;
                        c = 0.0;
                    }
                } else {
                    b = -c;
                    c = 0.0;
                }
            }
        }
    }
    if c == 0.0 {
        (Complex::new(a, 0.0), Complex::new(d, 0.0))
    } else {
        let im = b.abs().sqrt() * c.abs().sqrt();
        (Complex::new(a, im), Complex::new(d, -im))
    }
}

/// Eigenvalues of an upper Hessenberg matrix by the double-shift QR iteration of LAPACK `dlahqr` (eigenvalues
/// only: the transformations are applied to the active block alone). `None` if the iteration bound is hit.
fn hqr(h: &mut DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    let n = h.nrows();
    for j in 0..n {
        for i in j + 2..n {
            h[(i, j)] = 0.0;
        }
    }
    let mut ev = vec![Complex::new(0.0, 0.0); n];
    let ulp = f64::EPSILON;
    let smlnum = f64::MIN_POSITIVE * (n as f64 / ulp);
    let itmax = 30 * n.max(10);
    const KEXSH: usize = 10;
    const DAT1: f64 = 0.75;
    const DAT2: f64 = -0.4375;
    let mut kdefl = 0usize;
    // The active block is rows and columns l..=i; eigenvalues i+1.. are found.
    let mut i = n as isize - 1;
    while i >= 0 {
        let iu = i as usize;
        let mut l = 0usize;
        let mut converged = false;
        for _ in 0..=itmax {
            // A single negligible subdiagonal entry splits the block.
            let mut k = iu;
            while k > l {
                let hk = h[(k, k - 1)].abs();
                if hk <= smlnum {
                    break;
                }
                let mut tst = h[(k - 1, k - 1)].abs() + h[(k, k)].abs();
                if tst == 0.0 {
                    if k >= 2 {
                        tst += h[(k - 1, k - 2)].abs();
                    }
                    if k + 1 < n {
                        tst += h[(k + 1, k)].abs();
                    }
                }
                if hk <= ulp * tst {
                    let ab = hk.max(h[(k - 1, k)].abs());
                    let ba = hk.min(h[(k - 1, k)].abs());
                    let dkk = (h[(k - 1, k - 1)] - h[(k, k)]).abs();
                    let aa = h[(k, k)].abs().max(dkk);
                    let bb = h[(k, k)].abs().min(dkk);
                    let s = aa + ab;
                    if ba * (ab / s) <= smlnum.max(ulp * (bb * (aa / s))) {
                        break;
                    }
                }
                k -= 1;
            }
            l = k;
            if l > 0 {
                h[(l, l - 1)] = 0.0;
            }
            if l + 1 >= iu {
                converged = true;
                break;
            }
            kdefl += 1;
            // The shifts: the eigenvalues of the trailing 2x2 block, or an exceptional pair.
            let (h11, h12, h21, h22);
            if kdefl.is_multiple_of(2 * KEXSH) {
                let s = h[(iu, iu - 1)].abs() + h[(iu - 1, iu - 2)].abs();
                h11 = DAT1 * s + h[(iu, iu)];
                h12 = DAT2 * s;
                h21 = s;
                h22 = h11;
            } else if kdefl.is_multiple_of(KEXSH) {
                let s = h[(l + 1, l)].abs() + h[(l + 2, l + 1)].abs();
                h11 = DAT1 * s + h[(l, l)];
                h12 = DAT2 * s;
                h21 = s;
                h22 = h11;
            } else {
                h11 = h[(iu - 1, iu - 1)];
                h21 = h[(iu, iu - 1)];
                h12 = h[(iu - 1, iu)];
                h22 = h[(iu, iu)];
            }
            let s = h11.abs() + h12.abs() + h21.abs() + h22.abs();
            let (rt1r, rt1i, rt2r, rt2i);
            if s == 0.0 {
                (rt1r, rt1i, rt2r, rt2i) = (0.0, 0.0, 0.0, 0.0);
            } else {
                let (h11, h12, h21, h22) = (h11 / s, h12 / s, h21 / s, h22 / s);
                let tr = (h11 + h22) / 2.0;
                let det = (h11 - tr) * (h22 - tr) - h12 * h21;
                let rtdisc = det.abs().sqrt();
                if det >= 0.0 {
                    // A complex conjugate pair of shifts.
                    rt1r = tr * s;
                    rt2r = rt1r;
                    rt1i = rtdisc * s;
                    rt2i = -rt1i;
                } else {
                    // Two real shifts: use the one nearer h22 twice.
                    let (a1, a2) = (tr + rtdisc, tr - rtdisc);
                    let r = if (a1 - h22).abs() <= (a2 - h22).abs() { a1 } else { a2 } * s;
                    (rt1r, rt2r, rt1i, rt2i) = (r, r, 0.0, 0.0);
                }
            }
            // Two consecutive small subdiagonal entries: start the bulge at m.
            let mut v = [0.0f64; 3];
            let mut m = iu - 2;
            loop {
                let h21s = h[(m + 1, m)];
                let s = (h[(m, m)] - rt2r).abs() + rt2i.abs() + h21s.abs();
                let h21s = h21s / s;
                v[0] = h21s * h[(m, m + 1)] + (h[(m, m)] - rt1r) * ((h[(m, m)] - rt2r) / s) - rt1i * (rt2i / s);
                v[1] = h21s * (h[(m, m)] + h[(m + 1, m + 1)] - rt1r - rt2r);
                v[2] = h21s * h[(m + 2, m + 1)];
                let s = v[0].abs() + v[1].abs() + v[2].abs();
                v.iter_mut().for_each(|x| *x /= s);
                if m == l {
                    break;
                }
                let h00 = h[(m, m - 1)].abs() * (v[1].abs() + v[2].abs());
                let h01 = v[0].abs() * (h[(m - 1, m - 1)].abs() + h[(m, m)].abs() + h[(m + 1, m + 1)].abs());
                if h00 <= ulp * h01 {
                    break;
                }
                m -= 1;
            }
            // The double-shift QR sweep, chasing the bulge from m to i.
            for k in m..iu {
                let nr = 3.min(iu - k + 1);
                if k > m {
                    for j in 0..nr {
                        v[j] = h[(k + j, k - 1)];
                    }
                }
                let (beta, t1) = reflector(v[0], &mut v[1..nr]);
                v[0] = beta;
                if k > m {
                    h[(k, k - 1)] = beta;
                    h[(k + 1, k - 1)] = 0.0;
                    if k + 2 < iu + 1 {
                        h[(k + 2, k - 1)] = 0.0;
                    }
                } else if m > l {
                    // LAPACK's form of h(k, k-1) = -h(k, k-1), safe when v(2) and v(3) underflow.
                    h[(k, k - 1)] *= 1.0 - t1;
                }
                let v2 = v[1];
                let t2 = t1 * v2;
                if nr == 3 {
                    let v3 = v[2];
                    let t3 = t1 * v3;
                    for j in k..=iu {
                        let sum = h[(k, j)] + v2 * h[(k + 1, j)] + v3 * h[(k + 2, j)];
                        h[(k, j)] -= sum * t1;
                        h[(k + 1, j)] -= sum * t2;
                        h[(k + 2, j)] -= sum * t3;
                    }
                    for j in l..=(k + 3).min(iu) {
                        let sum = h[(j, k)] + v2 * h[(j, k + 1)] + v3 * h[(j, k + 2)];
                        h[(j, k)] -= sum * t1;
                        h[(j, k + 1)] -= sum * t2;
                        h[(j, k + 2)] -= sum * t3;
                    }
                } else if nr == 2 {
                    for j in k..=iu {
                        let sum = h[(k, j)] + v2 * h[(k + 1, j)];
                        h[(k, j)] -= sum * t1;
                        h[(k + 1, j)] -= sum * t2;
                    }
                    for j in l..=iu {
                        let sum = h[(j, k)] + v2 * h[(j, k + 1)];
                        h[(j, k)] -= sum * t1;
                        h[(j, k + 1)] -= sum * t2;
                    }
                }
            }
        }
        if !converged {
            return None;
        }
        if l == iu {
            ev[iu] = Complex::new(h[(iu, iu)], 0.0);
        } else {
            let (z1, z2) = eig2(h[(l, l)], h[(l, iu)], h[(iu, l)], h[(iu, iu)]);
            ev[l] = z1;
            ev[iu] = z2;
        }
        kdefl = 0;
        i = l as isize - 1;
    }
    Some(ev)
}

/// Sorts complex numbers by real part, then imaginary part.
pub fn sort(ev: &mut [Complex<f64>]) {
    ev.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
}

/// Spectral radius `max |λ|`.
pub fn spectral_radius(m: &DMatrix<f64>) -> Result<f64> {
    Ok(eigenvalues(m)?.iter().map(|z| z.norm()).fold(0.0, f64::max))
}

/// Certifies `ρ(F) < 1` without eigenvalues: `ρ(F)^m ≤ ‖F^m‖` for every norm, so `‖F^(2^j)‖_F < 1` for some
/// `j ≤ 40` proves stability. Returns `false` when no such `j` is found (ρ ≥ 1, or ρ within about `1e-12` of it);
/// the caller then decides with [`spectral_radius`]. A few small matrix products, cheaper than a Schur form.
pub fn certify_stable<D: Dim>(f: &OMatrix<f64, D, D>) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    let mut p = f.clone();
    for _ in 0..=40 {
        let nrm = p.norm();
        if nrm < 1.0 {
            return true;
        }
        if !(nrm < 1e150) {
            return false;
        }
        p = &p * &p;
    }
    false
}

/// The largest distance between `a` and `b` under the best greedy pairing (each element of `a`, taken in
/// order of its distance to its nearest partner, is matched to its nearest unused element of `b`).
/// Returns infinity when the lengths differ.
pub fn match_distance(a: &[Complex<f64>], b: &[Complex<f64>]) -> f64 {
    if a.len() != b.len() {
        return f64::INFINITY;
    }
    let mut used = vec![false; b.len()];
    let mut worst: f64 = 0.0;
    let mut order: Vec<usize> = (0..a.len()).collect();
    let nearest = |z: Complex<f64>| b.iter().map(|w| (z - w).norm()).fold(f64::INFINITY, f64::min);
    order.sort_by(|&i, &j| nearest(a[i]).total_cmp(&nearest(a[j])));
    for i in order {
        // NaN distances count as infinite, so an unused partner is always found.
        let mut best = (f64::INFINITY, usize::MAX);
        for (j, w) in b.iter().enumerate() {
            let d = (a[i] - w).norm();
            let d = if d.is_nan() { f64::INFINITY } else { d };
            if !used[j] && (best.1 == usize::MAX || d < best.0) {
                best = (d, j);
            }
        }
        used[best.1] = true;
        worst = worst.max(best.0);
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_has_conjugate_pair() {
        let m = DMatrix::from_row_slice(2, 2, &[0.0, -2.0, 2.0, 0.0]);
        let ev = eigenvalues(&m).unwrap();
        assert!((ev[0] - Complex::new(0.0, -2.0)).norm() < 1e-14);
        assert!((ev[1] - Complex::new(0.0, 2.0)).norm() < 1e-14);
        assert!((spectral_radius(&m).unwrap() - 2.0).abs() < 1e-14);
    }

    #[test]
    fn stability_certificate() {
        let slow = DMatrix::from_row_slice(2, 2, &[0.9999, 100.0, 0.0, 0.5]);
        assert!(certify_stable(&slow));
        let unstable = DMatrix::from_row_slice(2, 2, &[1.0001, 0.0, 0.0, 0.1]);
        assert!(!certify_stable(&unstable));
        let marginal = DMatrix::from_row_slice(2, 2, &[0.0, -1.0, 1.0, 0.0]);
        assert!(!certify_stable(&marginal));
    }

    #[test]
    fn matching_is_order_free() {
        let a = [Complex::new(1.0, 0.0), Complex::new(2.0, 1.0)];
        let b = [Complex::new(2.0, 1.0 + 1e-9), Complex::new(1.0, 0.0)];
        assert!(match_distance(&a, &b) < 2e-9);
        assert_eq!(match_distance(&a, &b[..1]), f64::INFINITY);
    }

    #[test]
    fn companion_of_known_roots() {
        // λ³ - 6λ² + 11λ - 6 = (λ-1)(λ-2)(λ-3)
        let m = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 6.0, -11.0, 6.0]);
        let ev = eigenvalues(&m).unwrap();
        for (z, r) in ev.iter().zip([1.0, 2.0, 3.0]) {
            assert!((z - Complex::new(r, 0.0)).norm() < 1e-10, "{ev:?}");
        }
    }
}

#[cfg(test)]
mod robustness {
    //! The QR iteration on the spectra where the plain double shift stalls: repeated, defective, zero,
    //! companion and badly scaled matrices, orders 1 to 12; each eigenvalue is checked by its backward error
    //! `σ_min(A - λI) / ‖A‖`, the spectrum by its trace.
    use super::*;
    use nalgebra::DVector;

    fn rnd(seed: &mut u64) -> f64 {
        crate::testutil::rnd(seed)
    }

    /// A random orthogonal matrix (the Q of a QR factorisation of a random matrix).
    fn orthogonal(n: usize, seed: &mut u64) -> DMatrix<f64> {
        DMatrix::from_fn(n, n, |_, _| rnd(seed)).qr().q()
    }

    /// `max_λ σ_min(A - λI) / max(‖A‖_F, tiny)` and the relative trace error.
    fn backward_errors(a: &DMatrix<f64>, ev: &[Complex<f64>]) -> (f64, f64) {
        let n = a.nrows();
        let ac = a.map(|v| Complex::new(v, 0.0));
        let scale = a.norm().max(f64::MIN_POSITIVE);
        let mut worst = 0.0f64;
        for z in ev {
            let shifted = &ac - DMatrix::<Complex<f64>>::identity(n, n) * *z;
            let smin = shifted.singular_values().iter().cloned().fold(f64::INFINITY, f64::min);
            worst = worst.max(smin / scale);
        }
        let tr: Complex<f64> = ev.iter().sum();
        let trace_err = (tr - Complex::new(a.trace(), 0.0)).norm() / scale;
        (worst, trace_err)
    }

    fn check(name: &str, a: &DMatrix<f64>) -> Vec<Complex<f64>> {
        let ev = eigenvalues(a).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(ev.len(), a.nrows(), "{name}");
        let (bw, tr) = backward_errors(a, &ev);
        let n = a.nrows() as f64;
        assert!(bw < 50.0 * n * f64::EPSILON, "{name}: backward error {bw:e}");
        assert!(tr < 50.0 * n * f64::EPSILON, "{name}: trace error {tr:e}");
        // Complex eigenvalues come in exact conjugate pairs.
        for z in &ev {
            if z.im != 0.0 {
                assert!(ev.iter().any(|w| *w == z.conj()), "{name}: {z} has no exact conjugate");
            }
        }
        ev
    }

    fn jordan(lambda: f64, k: usize) -> DMatrix<f64> {
        DMatrix::from_fn(k, k, |i, j| {
            if i == j {
                lambda
            } else if j == i + 1 {
                1.0
            } else {
                0.0
            }
        })
    }

    fn block_diag(blocks: &[DMatrix<f64>]) -> DMatrix<f64> {
        let n: usize = blocks.iter().map(|b| b.nrows()).sum();
        let mut m = DMatrix::zeros(n, n);
        let mut o = 0;
        for b in blocks {
            m.view_mut((o, o), b.shape()).copy_from(b);
            o += b.nrows();
        }
        m
    }

    #[test]
    fn scaled_identities_and_zero_matrices() {
        for n in 1..=12 {
            let ev = check("zero", &DMatrix::zeros(n, n));
            assert!(ev.iter().all(|z| *z == Complex::new(0.0, 0.0)));
            let ev = check("0.5 I", &(DMatrix::identity(n, n) * 0.5));
            assert!(ev.iter().all(|z| *z == Complex::new(0.5, 0.0)), "{ev:?}");
            for c in [1e-300, 1e-150, 1e150, 1e300] {
                let ev = eigenvalues(&(DMatrix::identity(n, n) * c)).unwrap();
                assert!(ev.iter().all(|z| *z == Complex::new(c, 0.0)), "{c}: {ev:?}");
            }
        }
    }

    #[test]
    fn regression_dlqr_closed_loop_with_seven_fixed_modes() {
        // dlqr(0.5 I₈, ones(8), I₈, 1): A - BK has the eigenvalue 0.5 seven times (the modes orthogonal to B
        // keep it) and one more; nalgebra's Schur iteration gave up on it.
        let a = DMatrix::identity(8, 8) * 0.5;
        let b = DMatrix::from_element(8, 1, 1.0);
        let s = crate::design::riccati::dare(&a, &b, &DMatrix::identity(8, 8), &DMatrix::identity(1, 1)).unwrap();
        let ev = check("0.5 I - 1 K", &(&a - &b * &s.k));
        assert_eq!(
            ev.iter()
                .filter(|z| (*z - Complex::new(0.5, 0.0)).norm() < 1e-12)
                .count(),
            7,
            "{ev:?}"
        );
    }

    #[test]
    fn repeated_spectra_under_orthogonal_similarity() {
        let mut seed = 314u64;
        for n in 1..=12 {
            for trial in 0..6 {
                // A few distinct values, each repeated: diagonal matrices hidden by a rotation of the basis.
                let values: Vec<f64> = (0..n)
                    .map(|i| [0.5, -0.3, 0.5, 2.0][(i + trial) % (1 + trial % 4)])
                    .collect();
                let d = DMatrix::from_diagonal(&DVector::from_vec(values.clone()));
                let q = orthogonal(n, &mut seed);
                let a = &q * d * q.transpose();
                let ev = check(&format!("repeated n={n} trial={trial}"), &a);
                // Symmetric: the eigenvalues are well conditioned even when repeated.
                let mut want: Vec<Complex<f64>> = values.iter().map(|v| Complex::new(*v, 0.0)).collect();
                sort(&mut want);
                assert!(match_distance(&ev, &want) < 1e-13, "n={n}: {ev:?}");
            }
        }
    }

    #[test]
    fn jordan_blocks_and_defective_spectra() {
        let mut seed = 2718u64;
        for n in 1..=12 {
            for lambda in [0.0, 0.5, -1.0, 3.0] {
                let j = jordan(lambda, n);
                let ev = check(&format!("J_{n}({lambda})"), &j);
                // Upper triangular: exact.
                assert!(ev.iter().all(|z| *z == Complex::new(lambda, 0.0)), "{ev:?}");
                // Hidden by a similarity, a Jordan block of order k scatters by about eps^(1/k) (the
                // conditioning of a defective eigenvalue); the mean stays at lambda.
                let q = orthogonal(n, &mut seed);
                let a = &q * &j * q.transpose();
                let ev = check(&format!("Q J_{n}({lambda}) Qᵀ"), &a);
                let spread = ev.iter().map(|z| (z - lambda).norm()).fold(0.0, f64::max);
                let bound = 10.0 * (f64::EPSILON * a.norm()).powf(1.0 / n as f64) * (1.0 + a.norm());
                assert!(spread <= bound, "n={n} λ={lambda}: spread {spread:e} > {bound:e}");
            }
            // Several Jordan blocks of one eigenvalue and a repeated complex pair.
            if n >= 4 {
                let rot = DMatrix::from_row_slice(2, 2, &[0.3, -0.4, 0.4, 0.3]);
                let blocks = [jordan(0.5, n - 4), rot.clone(), rot];
                let a = block_diag(&blocks[(n == 4) as usize..]);
                let q = orthogonal(a.nrows(), &mut seed);
                check(&format!("blocks n={n}"), &(&q * &a * q.transpose()));
            }
        }
    }

    #[test]
    fn nilpotent_shifts_and_companion_matrices() {
        for n in 2..=12 {
            // The lower shift: Hessenberg with unit subdiagonal, every eigenvalue 0 (defective of order n).
            let s = DMatrix::from_fn(n, n, |i, j| if i == j + 1 { 1.0 } else { 0.0 });
            let ev = check(&format!("lower shift {n}"), &s);
            assert!(ev.iter().all(|z| z.norm() < 1e-12), "{ev:?}");
            // λⁿ - 1: the n-th roots of unity, a well-conditioned companion matrix.
            let mut c = s.clone();
            c[(0, n - 1)] = 1.0;
            let ev = check(&format!("roots of unity {n}"), &c);
            for z in &ev {
                assert!((z.norm() - 1.0).abs() < 1e-13, "{ev:?}");
            }
            // (λ - 1/2)ⁿ: a companion matrix with one defective eigenvalue of order n.
            let mut c = s.clone();
            let mut binom = 1.0;
            for k in 0..n {
                // coefficient of λ^(n-1-k) in (λ - 1/2)ⁿ, negated into the first row of the companion matrix
                binom = binom * (n - k) as f64 / (k + 1) as f64;
                c[(0, k)] = -binom * (-0.5f64).powi(k as i32 + 1);
            }
            check(&format!("(λ - 1/2)^{n}"), &c);
        }
    }

    #[test]
    fn seeded_random_and_badly_scaled_matrices() {
        let mut seed = 42u64;
        for n in 1..=12 {
            for _ in 0..20 {
                let a = DMatrix::from_fn(n, n, |_, _| rnd(&mut seed));
                check(&format!("random {n}"), &a);
                // Graded: entries spanning 20 orders of magnitude (balancing territory).
                let d = DVector::from_fn(n, |i, _| 10f64.powi(2 * i as i32 - n as i32));
                let g = DMatrix::from_diagonal(&d) * &a * DMatrix::from_diagonal(&d.map(|v| 1.0 / v));
                let ev = eigenvalues(&g).unwrap();
                let ev0 = eigenvalues(&a).unwrap();
                assert!(match_distance(&ev, &ev0) < 1e-8 * (1.0 + a.norm()), "graded n={n}");
                for c in [1e-300, 1e300] {
                    let ev = eigenvalues(&(&a * c)).unwrap();
                    let back: Vec<Complex<f64>> = ev.iter().map(|z| z / c).collect();
                    assert!(match_distance(&back, &ev0) < 1e-12 * (1.0 + a.norm()), "{c}·A n={n}");
                }
            }
        }
    }
}
