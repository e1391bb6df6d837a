//! A compact dense Levenberg-Marquardt solver for small nonlinear least-squares problems.
//!
//! Minimises `½ Σ rᵢ(p)²` with Marquardt's scaling (`JᵀJ + λ diag(JᵀJ)`). Problems supply
//! residuals and, optionally, an analytic Jacobian; the default Jacobian is central
//! differences, which is exact enough for convergence (the optimum itself depends only on
//! the residuals).

use nalgebra::{DMatrix, DVector};

/// A least-squares problem.
pub trait Problem {
    fn num_params(&self) -> usize;
    fn num_residuals(&self) -> usize;
    /// Writes the residuals at `p` into `out` (length `num_residuals`).
    fn residuals(&self, p: &[f64], out: &mut [f64]);
    /// Writes the Jacobian at `p` into `jac` (`num_residuals x num_params`); central
    /// differences by default.
    fn jacobian(&self, p: &[f64], jac: &mut DMatrix<f64>) {
        numeric_jacobian(self, p, jac);
    }
}

/// Central-difference Jacobian of any problem.
pub fn numeric_jacobian<P: Problem + ?Sized>(problem: &P, p: &[f64], jac: &mut DMatrix<f64>) {
    let m = problem.num_residuals();
    let mut q = p.to_vec();
    let mut rp = vec![0.0; m];
    let mut rm = vec![0.0; m];
    for j in 0..p.len() {
        let h = 1e-6 * p[j].abs().max(1e-3);
        q[j] = p[j] + h;
        problem.residuals(&q, &mut rp);
        q[j] = p[j] - h;
        problem.residuals(&q, &mut rm);
        q[j] = p[j];
        for i in 0..m {
            jac[(i, j)] = (rp[i] - rm[i]) / (2.0 * h);
        }
    }
}

facecap_core::with_defaults! {
    /// Stopping rules.
    #[derive(Debug, Clone, PartialEq)]
    pub struct LmOptions {
        pub max_iters: usize = 100,
        /// Stop when the relative decrease of the cost falls below this.
        pub ftol: f64 = 1e-14,
        /// Stop when the relative step falls below this.
        pub xtol: f64 = 1e-12,
    }
}

/// The outcome of [`levenberg_marquardt`].
#[derive(Debug, Clone, PartialEq)]
pub struct LmResult {
    pub params: Vec<f64>,
    /// Sum of squared residuals at `params`.
    pub cost: f64,
    pub iterations: usize,
}

/// Minimises the problem's sum of squared residuals from `p0`.
pub fn levenberg_marquardt<P: Problem + ?Sized>(
    problem: &P,
    p0: &[f64],
    opts: &LmOptions,
) -> LmResult {
    let n = problem.num_params();
    let m = problem.num_residuals();
    let mut p = p0.to_vec();
    let mut r = vec![0.0; m];
    problem.residuals(&p, &mut r);
    let mut cost: f64 = r.iter().map(|v| v * v).sum();
    let mut jac = DMatrix::zeros(m, n);
    let mut lambda = 1e-3;
    let mut trial = vec![0.0; n];
    let mut rt = vec![0.0; m];
    let mut iters = 0;
    while iters < opts.max_iters {
        iters += 1;
        problem.jacobian(&p, &mut jac);
        let jt = jac.transpose();
        let jtj = &jt * &jac;
        let g = &jt * DVector::from_column_slice(&r);
        let mut improved = false;
        let mut converged = false;
        for _ in 0..20 {
            let mut a = jtj.clone();
            for i in 0..n {
                let d = jtj[(i, i)].max(1e-12);
                a[(i, i)] += lambda * d;
            }
            let Some(ch) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let delta = ch.solve(&(-&g));
            for i in 0..n {
                trial[i] = p[i] + delta[i];
            }
            problem.residuals(&trial, &mut rt);
            let c: f64 = rt.iter().map(|v| v * v).sum();
            let pnorm = p.iter().map(|v| v * v).sum::<f64>().sqrt();
            if c.is_finite() && c <= cost {
                let rel = (cost - c) / cost.max(1e-300);
                p.copy_from_slice(&trial);
                std::mem::swap(&mut r, &mut rt);
                cost = c;
                lambda = (lambda * 0.1).max(1e-12);
                improved = true;
                if rel < opts.ftol || delta.norm() < opts.xtol * (pnorm + opts.xtol) {
                    converged = true;
                }
                break;
            }
            if delta.norm() < opts.xtol * (pnorm + opts.xtol) {
                converged = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved || converged {
            break;
        }
    }
    LmResult {
        params: p,
        cost,
        iterations: iters,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Rosenbrock;
    impl Problem for Rosenbrock {
        fn num_params(&self) -> usize {
            2
        }
        fn num_residuals(&self) -> usize {
            2
        }
        fn residuals(&self, p: &[f64], out: &mut [f64]) {
            out[0] = 1.0 - p[0];
            out[1] = 10.0 * (p[1] - p[0] * p[0]);
        }
    }

    #[test]
    fn rosenbrock_converges() {
        let r = levenberg_marquardt(&Rosenbrock, &[-1.2, 1.0], &LmOptions::default());
        assert!(
            (r.params[0] - 1.0).abs() < 1e-8 && (r.params[1] - 1.0).abs() < 1e-8,
            "{r:?}"
        );
    }
}
