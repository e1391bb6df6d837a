//! Temporal smoothing of tracked landmarks: the One Euro filter.
//!
//! Casiez, Roussel and Vogel ("1€ Filter: A Simple Speed-based Low-pass Filter for
//! Noisy Input in Interactive Systems", CHI 2012) low-pass filter each value with a
//! cutoff that rises with its speed: slow movement (where jitter shows) is smoothed
//! hard, fast movement (where lag shows) hardly at all. For a sample `x` after `dt`
//! seconds (their eqs. 1-5):
//!
//! `α(f) = 1 / (1 + 1 / (2π f dt))`, `ẋ = (x − x̂₋)/dt`, `d̂ = α(f_d) ẋ + (1 − α(f_d)) d̂₋`,
//! `f_c = f_min + β |d̂|`, `x̂ = α(f_c) x + (1 − α(f_c)) x̂₋`.
//!
//! [`LandmarkSmoother`] runs one filter per coordinate of a shape, with the speed measured
//! in units of the face's size (the mean of its bounding box's width and height) as
//! MediaPipe's face landmark graph does (its `value_scale`), so that one set of
//! parameters suits every face size; the values themselves are filtered as they are
//! (dividing them by a size that itself jitters from frame to frame would add jitter
//! far from the origin). The defaults are MediaPipe's (`min_cutoff` 0.05 Hz, `beta` 80,
//! derivative cutoff 1 Hz).

use nalgebra::Vector3;

/// The filter's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneEuroSettings {
    /// The cutoff frequency at rest, Hz (`f_min`).
    pub min_cutoff: f64,
    /// How fast the cutoff rises with speed (`β`, per unit of speed).
    pub beta: f64,
    /// The cutoff of the speed estimate, Hz (`f_d`).
    pub d_cutoff: f64,
}

impl Default for OneEuroSettings {
    fn default() -> Self {
        OneEuroSettings {
            min_cutoff: 0.05,
            beta: 80.0,
            d_cutoff: 1.0,
        }
    }
}

impl OneEuroSettings {
    /// Checks that every parameter is finite, the cutoffs positive and `beta` not
    /// negative; the error names the parameter.
    pub fn check(&self) -> Result<(), String> {
        for (name, v, zero_ok) in [
            ("min_cutoff", self.min_cutoff, false),
            ("beta", self.beta, true),
            ("d_cutoff", self.d_cutoff, false),
        ] {
            if !v.is_finite() || v < 0.0 || (!zero_ok && v == 0.0) {
                return Err(format!(
                    "{name} must be a finite {} number, got {v}",
                    if zero_ok { "non-negative" } else { "positive" }
                ));
            }
        }
        Ok(())
    }
}

/// `α` of a first-order low-pass filter with cutoff `f` (Hz) at sample interval `dt` (s).
#[inline]
pub fn alpha(f: f64, dt: f64) -> f64 {
    let tau = 1.0 / (2.0 * std::f64::consts::PI * f);
    1.0 / (1.0 + tau / dt)
}

/// One value's One Euro filter.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OneEuro {
    state: Option<(f64, f64)>,
}

impl OneEuro {
    /// Filters sample `x` taken `dt` seconds after the previous one (the first sample
    /// passes unchanged). A non-positive or non-finite `dt` passes `x` unchanged and
    /// restarts the filter there.
    pub fn filter(&mut self, x: f64, dt: f64, s: &OneEuroSettings) -> f64 {
        self.filter_scaled(x, dt, 1.0, s)
    }

    /// [`OneEuro::filter`] with the speed measured in units of `scale` (the value
    /// itself is filtered as it is): `β` then means the same for a face of any size.
    pub fn filter_scaled(&mut self, x: f64, dt: f64, scale: f64, s: &OneEuroSettings) -> f64 {
        let Some((prev, d_prev)) = self.state.filter(|_| dt.is_finite() && dt > 0.0) else {
            self.state = Some((x, 0.0));
            return x;
        };
        let d = (x - prev) / (dt * scale);
        let d_hat = d_prev + alpha(s.d_cutoff, dt) * (d - d_prev);
        let cutoff = s.min_cutoff + s.beta * d_hat.abs();
        let x_hat = prev + alpha(cutoff, dt) * (x - prev);
        self.state = Some((x_hat, d_hat));
        x_hat
    }

    /// Forgets the past: the next sample passes unchanged.
    pub fn reset(&mut self) {
        self.state = None;
    }
}

/// One Euro filters over every coordinate of a landmark shape, speeds in units of the
/// face's size (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkSmoother {
    /// The parameters.
    pub settings: OneEuroSettings,
    filters: Vec<OneEuro>,
}

impl LandmarkSmoother {
    /// A smoother with `settings`.
    pub fn new(settings: OneEuroSettings) -> Self {
        LandmarkSmoother {
            settings,
            filters: Vec::new(),
        }
    }

    /// Smooths `points` (any units; x, y give the face's size) taken `dt` seconds after
    /// the previous shape, in place. A shape of another point count, or without a
    /// positive finite size, restarts the filters.
    pub fn smooth(&mut self, points: &mut [Vector3<f64>], dt: f64) {
        let size = face_size(points);
        if self.filters.len() != 3 * points.len() || !(size > 0.0 && size.is_finite()) {
            self.filters = vec![OneEuro::default(); 3 * points.len()];
            if !(size > 0.0 && size.is_finite()) {
                return;
            }
        }
        for (p, f) in points.iter_mut().zip(self.filters.chunks_exact_mut(3)) {
            for k in 0..3 {
                p[k] = f[k].filter_scaled(p[k], dt, size, &self.settings);
            }
        }
    }

    /// Forgets the past (after a lost frame: the face that comes back is not pulled
    /// towards where it was).
    pub fn reset(&mut self) {
        self.filters.clear();
    }
}

/// The mean of a shape's bounding-box width and height (0 for fewer than two points).
fn face_size(points: &[Vector3<f64>]) -> f64 {
    if points.len() < 2 {
        return 0.0;
    }
    let (mut lo, mut hi) = (points[0], points[0]);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    0.5 * ((hi.x - lo.x) + (hi.y - lo.y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn alpha_is_the_low_pass_of_the_cutoff() {
        // τ = 1/(2π f): at f = 1/(2π) Hz, τ = 1 s and dt = 1 s gives α = 1/2.
        assert!((alpha(1.0 / (2.0 * std::f64::consts::PI), 1.0) - 0.5).abs() < 1e-12);
        assert!(alpha(1000.0, 1.0) > 0.999 && alpha(1e-6, 1.0) < 1e-5);
    }

    #[test]
    fn with_beta_zero_it_is_a_plain_exponential_filter() {
        let s = OneEuroSettings {
            min_cutoff: 2.0,
            beta: 0.0,
            d_cutoff: 1.0,
        };
        let mut f = OneEuro::default();
        let dt = 0.04;
        let a = alpha(2.0, dt);
        assert_eq!(f.filter(0.0, dt, &s), 0.0);
        // A step from 0 to 1: after n samples, 1 - (1 - α)^n.
        for n in 1..20 {
            let y = f.filter(1.0, dt, &s);
            assert!((y - (1.0 - (1.0 - a).powi(n))).abs() < 1e-12, "{n}: {y}");
        }
    }

    #[test]
    fn it_cuts_jitter_at_rest_and_follows_fast_movement() {
        let s = OneEuroSettings::default();
        let dt = 1.0 / 30.0;
        let mut rng = Rng::new(5);
        // At rest: jitter of 0.2% of the face size (0.3 px on a 150-pixel face, about
        // franck's) is cut to 0.49 of it (measured; without the filter, 1).
        let mut f = OneEuro::default();
        let mut out = Vec::new();
        for _ in 0..600 {
            out.push(f.filter(0.5 + 0.002 * rng.normal(), dt, &s));
        }
        let tail = &out[100..];
        let mean = tail.iter().sum::<f64>() / tail.len() as f64;
        let sd = (tail.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / tail.len() as f64).sqrt();
        eprintln!("sd at rest {:.3} of the input's", sd / 0.002);
        assert!(sd < 0.6 * 0.002, "sd at rest {sd}");
        // A fast ramp (a face width a second, a quick head movement): after a second the
        // output trails the input by under a fifth of a frame's movement.
        let mut f = OneEuro::default();
        let mut lag = 0.0;
        for i in 0..60 {
            let x = i as f64 * dt;
            lag = x - f.filter(x, dt, &s);
        }
        eprintln!("lag {:.3} frames of movement", lag / dt);
        assert!(lag.abs() < 0.2 * dt, "lag {lag} after a second of movement");
    }

    #[test]
    fn the_smoother_works_in_face_units_and_restarts() {
        let shape = |scale: f64, dx: f64| -> Vec<Vector3<f64>> {
            (0..5)
                .map(|i| Vector3::new(scale * i as f64 + dx, scale * (i % 2) as f64, 0.0))
                .collect()
        };
        // The same relative jitter at two face sizes is smoothed the same, relative to
        // the size.
        let run = |scale: f64| {
            let mut sm = LandmarkSmoother::new(OneEuroSettings::default());
            let mut rng = Rng::new(9);
            let mut last = 0.0;
            for _ in 0..200 {
                let mut p = shape(scale, 0.01 * scale * rng.normal());
                sm.smooth(&mut p, 1.0 / 30.0);
                last = p[0].x / scale;
            }
            last
        };
        assert!((run(1.0) - run(400.0)).abs() < 1e-9);
        // A restart passes the next shape unchanged.
        let mut sm = LandmarkSmoother::new(OneEuroSettings::default());
        let mut a = shape(10.0, 0.0);
        sm.smooth(&mut a, 0.04);
        sm.reset();
        let mut b = shape(10.0, 5.0);
        let want = b.clone();
        sm.smooth(&mut b, 0.04);
        assert_eq!(b, want);
        assert!(
            OneEuroSettings {
                beta: -1.0,
                ..Default::default()
            }
            .check()
            .unwrap_err()
            .contains("beta")
        );
        assert!(
            OneEuroSettings {
                min_cutoff: 0.0,
                ..Default::default()
            }
            .check()
            .is_err()
        );
    }
}
