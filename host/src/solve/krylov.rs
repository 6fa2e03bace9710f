//! BiCGSTAB (van der Vorst, 1992) on plain slices, with a matrix-free operator.
//!
//! Policy iteration solves `(I - gamma P_pi) V = r_pi`, a non-symmetric system whose
//! spectrum lies in the disc of radius `gamma` around 1, so every eigenvalue has a positive
//! real part: the setting BiCGSTAB is made for. It needs two operator applications an
//! iteration and seven vectors of scratch, and never forms the matrix.
//!
//! The solver measures the residual with a caller's seminorm (policy iteration uses the
//! span `max - min`, which is what MacQueen's bounds see) and stops on the first of:
//!
//! * **converged**: the residual is at most `max(absolute, relative * |r_0|)`;
//! * **breakdown**: a denominator of the recurrences vanishes (`<r0, r>` or `<r0, A p>`
//!   below `EPSILON` times the product of the norms, `<t, t> = 0`, `omega = 0`) or a
//!   scalar is not finite; the method cannot continue;
//! * **stalled**: over the last [`Bicgstab::stall_window`] iterations the smallest residual
//!   seen shrank by less than the factor [`Bicgstab::stall_factor`];
//! * **iteration cap** reached.
//!
//! On every stop short of convergence `x` holds the iterate with the smallest residual
//! seen (BiCGSTAB's residual is not monotone), so a fallback starts from the best point.

/// Settings of [`bicgstab`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bicgstab {
    /// Stop when the residual seminorm is at most this.
    pub absolute: f64,
    /// ... or at most this times the initial residual's.
    pub relative: f64,
    /// Iteration cap (two operator applications each).
    pub max_iterations: usize,
    /// Iterations over which the residual must shrink by [`Bicgstab::stall_factor`].
    pub stall_window: usize,
    /// The least shrinking of the best residual over a window that is not a stall.
    pub stall_factor: f64,
}

/// Why [`bicgstab`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stop {
    /// The residual reached the target.
    Converged,
    /// A recurrence's denominator vanished or a scalar was not finite.
    Breakdown,
    /// The residual did not shrink enough over a window.
    Stalled,
    /// The iteration cap was reached.
    IterationCap,
}

/// What [`bicgstab`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Outcome {
    /// Why it stopped.
    pub stop: Stop,
    /// Iterations done.
    pub iterations: usize,
    /// Operator applications done (including the initial residual's).
    pub applications: usize,
    /// The (recursive) residual seminorm of the returned `x`.
    pub residual: f64,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The seven vectors of [`bicgstab`], owned by the caller so that repeated solves (one per
/// policy evaluation) allocate nothing.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch {
    r: Vec<f64>,
    r_hat: Vec<f64>,
    best_x: Vec<f64>,
    p: Vec<f64>,
    v: Vec<f64>,
    s: Vec<f64>,
    t: Vec<f64>,
}

impl Scratch {
    /// Scratch for systems of `n` unknowns.
    pub(crate) fn new(n: usize) -> Scratch {
        let zeros = || vec![0.0; n];
        Scratch {
            r: zeros(),
            r_hat: zeros(),
            best_x: zeros(),
            p: zeros(),
            v: zeros(),
            s: zeros(),
            t: zeros(),
        }
    }

    /// Every vector `n` long and zero, as freshly allocated ones would be (resized only
    /// when `n` changes).
    fn reset(&mut self, n: usize) {
        for x in [
            &mut self.r,
            &mut self.r_hat,
            &mut self.best_x,
            &mut self.p,
            &mut self.v,
            &mut self.s,
            &mut self.t,
        ] {
            x.clear();
            x.resize(n, 0.0);
        }
    }
}

/// Solve `A x = b` from the start `x`, where `apply(y, out)` sets `out = A y` and
/// `measure` is the residual seminorm (see the module docs), in the caller's `scratch`.
pub(crate) fn bicgstab(
    mut apply: impl FnMut(&[f64], &mut [f64]),
    measure: impl Fn(&[f64]) -> f64,
    b: &[f64],
    x: &mut [f64],
    settings: &Bicgstab,
    scratch: &mut Scratch,
) -> Outcome {
    scratch.reset(b.len());
    let Scratch {
        r,
        r_hat,
        best_x,
        p,
        v,
        s,
        t,
    } = scratch;
    apply(x, r);
    r.iter_mut().zip(b).for_each(|(ri, &bi)| *ri = bi - *ri);
    let mut applications = 1;
    let r0_measure = measure(r);
    let target = settings.absolute.max(settings.relative * r0_measure);
    let mut best = r0_measure;
    best_x.copy_from_slice(x);
    let mut checkpoint = best;
    let done = |stop, iterations, applications, residual| Outcome {
        stop,
        iterations,
        applications,
        residual,
    };
    if r0_measure <= target {
        return done(Stop::Converged, 0, applications, r0_measure);
    }
    r_hat.copy_from_slice(r);
    let r_hat_norm = dot(r_hat, r_hat).sqrt();
    let (mut rho, mut alpha, mut omega) = (1.0, 1.0, 1.0);
    let mut iterations = 0;
    let stop = loop {
        if iterations >= settings.max_iterations {
            break Stop::IterationCap;
        }
        iterations += 1;
        let rho_next = dot(r_hat, r);
        if !rho_next.is_finite() || rho_next.abs() <= f64::EPSILON * r_hat_norm * dot(r, r).sqrt() {
            break Stop::Breakdown;
        }
        let beta = (rho_next / rho) * (alpha / omega);
        for ((pi, &ri), &vi) in p.iter_mut().zip(r.iter()).zip(v.iter()) {
            *pi = ri + beta * (*pi - omega * vi);
        }
        apply(p, v);
        applications += 1;
        let den = dot(r_hat, v);
        if !den.is_finite() || den.abs() <= f64::EPSILON * r_hat_norm * dot(v, v).sqrt() {
            break Stop::Breakdown;
        }
        alpha = rho_next / den;
        for ((si, &ri), &vi) in s.iter_mut().zip(r.iter()).zip(v.iter()) {
            *si = ri - alpha * vi;
        }
        let s_measure = measure(s);
        if s_measure <= target {
            x.iter_mut()
                .zip(p.iter())
                .for_each(|(xi, &pi)| *xi += alpha * pi);
            return done(Stop::Converged, iterations, applications, s_measure);
        }
        apply(s, t);
        applications += 1;
        let tt = dot(t, t);
        omega = dot(t, s) / tt;
        if !omega.is_finite() || omega == 0.0 {
            // Keep the half step: it is a valid iterate with residual s.
            x.iter_mut()
                .zip(p.iter())
                .for_each(|(xi, &pi)| *xi += alpha * pi);
            if s_measure < best {
                best = s_measure;
                best_x.copy_from_slice(x);
            }
            break Stop::Breakdown;
        }
        for (((xi, &pi), &si), (ri, &ti)) in x
            .iter_mut()
            .zip(p.iter())
            .zip(s.iter())
            .zip(r.iter_mut().zip(t.iter()))
        {
            *xi += alpha * pi + omega * si;
            *ri = si - omega * ti;
        }
        let r_measure = measure(r);
        if r_measure <= target {
            return done(Stop::Converged, iterations, applications, r_measure);
        }
        if r_measure < best {
            best = r_measure;
            best_x.copy_from_slice(x);
        }
        if iterations % settings.stall_window == 0 {
            if best > settings.stall_factor * checkpoint {
                break Stop::Stalled;
            }
            checkpoint = best;
        }
        rho = rho_next;
    };
    x.copy_from_slice(best_x);
    done(stop, iterations, applications, best)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sup(x: &[f64]) -> f64 {
        x.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    }

    const SETTINGS: Bicgstab = Bicgstab {
        absolute: 1e-12,
        relative: 0.0,
        max_iterations: 500,
        stall_window: 50,
        stall_factor: 0.5,
    };

    /// A non-symmetric tridiagonal system `(4 + i/n) x_i - x_(i-1) - 2 x_(i+1)`, solved
    /// from zero and checked against the known solution it was made from.
    #[test]
    fn bicgstab_solves_a_nonsymmetric_system() {
        let n = 200;
        let apply = |y: &[f64], out: &mut [f64]| {
            for i in 0..n {
                let left = if i > 0 { y[i - 1] } else { 0.0 };
                let right = if i + 1 < n { y[i + 1] } else { 0.0 };
                out[i] = (4.0 + i as f64 / n as f64) * y[i] - left - 2.0 * right;
            }
        };
        let truth: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut b = vec![0.0; n];
        apply(&truth, &mut b);
        let mut x = vec![0.0; n];
        let out = bicgstab(apply, sup, &b, &mut x, &SETTINGS, &mut Scratch::default());
        assert_eq!(out.stop, Stop::Converged, "{out:?}");
        assert_eq!(out.applications, 2 * out.iterations + 1);
        let err = x
            .iter()
            .zip(&truth)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-10, "error {err}");
    }

    /// A rotation: `A r` is orthogonal to `r`, so `<r0, A p>` vanishes at once.
    #[test]
    fn bicgstab_reports_a_breakdown() {
        let apply = |y: &[f64], out: &mut [f64]| {
            out[0] = y[1];
            out[1] = -y[0];
        };
        let mut x = vec![0.0; 2];
        let out = bicgstab(
            apply,
            sup,
            &[1.0, 0.0],
            &mut x,
            &SETTINGS,
            &mut Scratch::new(2),
        );
        assert_eq!(out.stop, Stop::Breakdown, "{out:?}");
        assert_eq!(x, vec![0.0, 0.0], "the best iterate is the start");
    }

    #[test]
    fn bicgstab_stops_at_its_cap_with_the_best_iterate() {
        let n = 50;
        let apply = |y: &[f64], out: &mut [f64]| {
            for i in 0..n {
                let left = if i > 0 { y[i - 1] } else { 0.0 };
                out[i] = 2.0 * y[i] - left;
            }
        };
        let b = vec![1.0; n];
        let mut x = vec![0.0; n];
        let capped = Bicgstab {
            max_iterations: 1,
            ..SETTINGS
        };
        let out = bicgstab(apply, sup, &b, &mut x, &capped, &mut Scratch::new(7));
        assert_eq!(out.stop, Stop::IterationCap);
        assert!(out.residual < 1.0, "one iteration reduces the residual");
        let mut ax = vec![0.0; n];
        apply(&x, &mut ax);
        let true_residual = sup(&b.iter().zip(&ax).map(|(b, a)| b - a).collect::<Vec<_>>());
        assert!((true_residual - out.residual).abs() < 1e-12);
    }
}
