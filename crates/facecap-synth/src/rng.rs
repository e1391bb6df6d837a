//! Deterministic noise.
//!
//! Everything random in the generator comes from facecap's one seeded generator,
//! [`facecap_core::rng::Rng`]; each item of a database gets its own generator from
//! [`facecap_core::rng::Rng::derive`] (the master seed and a stream label), so the items can be rendered in
//! any order, on any number of threads, with the same result.
//!
//! [`value_noise2`] and [`fbm2`] are lattice value noise and its fractal sum, hashed from
//! integer coordinates (no tables), used for the skin texture and the background.

#[cfg(doc)]
use facecap_core::rng::Rng;
use facecap_core::rng::splitmix64;

/// A hash of integer lattice coordinates and a seed to [0, 1).
pub fn hash2(ix: i64, iy: i64, seed: u64) -> f64 {
    let mut h = seed ^ 0x2545_F491_4F6C_DD1D;
    h ^= (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    h = h.rotate_left(31).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    let mut st = h;
    (splitmix64(&mut st) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

fn smooth(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

/// Value noise in [0, 1) on the integer lattice, smoothly interpolated.
pub fn value_noise2(x: f64, y: f64, seed: u64) -> f64 {
    let fx = x.floor();
    let fy = y.floor();
    let (ix, iy) = (fx as i64, fy as i64);
    let (tx, ty) = (smooth(x - fx), smooth(y - fy));
    let a = hash2(ix, iy, seed);
    let b = hash2(ix + 1, iy, seed);
    let c = hash2(ix, iy + 1, seed);
    let d = hash2(ix + 1, iy + 1, seed);
    let top = a + (b - a) * tx;
    let bot = c + (d - c) * tx;
    top + (bot - top) * ty
}

/// Fractal sum of `octaves` value-noise octaves (frequency doubling, amplitude halving),
/// centred on zero: roughly in [-0.5, 0.5].
pub fn fbm2(x: f64, y: f64, octaves: u32, seed: u64) -> f64 {
    let mut sum = 0.0;
    let mut amp = 0.5;
    let mut f = 1.0;
    let mut norm = 0.0;
    for o in 0..octaves {
        sum += amp * (value_noise2(x * f, y * f, seed.wrapping_add(o as u64 * 7919)) - 0.5);
        norm += amp;
        amp *= 0.5;
        f *= 2.0;
    }
    if norm > 0.0 { sum / norm } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashes_are_pinned() {
        // The database's bytes depend on it.
        assert_eq!(hash2(3, -4, 5), 0.6718754022747951);
    }

    #[test]
    fn noise_is_continuous_and_bounded() {
        for i in 0..200 {
            let x = i as f64 * 0.137;
            let a = value_noise2(x, 0.3, 1);
            let b = value_noise2(x + 1e-6, 0.3, 1);
            assert!((0.0..1.0).contains(&a));
            assert!((a - b).abs() < 1e-4);
            let f = fbm2(x, 1.7, 4, 3);
            assert!(f.abs() <= 0.5);
        }
    }
}
