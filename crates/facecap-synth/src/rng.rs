//! Deterministic random numbers and noise.
//!
//! Everything random in the generator comes from [`Rng`], a xoshiro256** generator seeded
//! through SplitMix64 (Blackman and Vigna, "Scrambled linear pseudorandom number
//! generators", 2021). It is implemented here, not taken from a crate, so that a seed gives
//! the same numbers whatever crate versions are built: the database's bytes depend on it.
//! Each item of a database gets its own generator from [`Rng::derive`] (the master seed
//! and a stream label), so the items can be rendered in any order, on any number of
//! threads, with the same result.
//!
//! [`value_noise2`] and [`fbm2`] are lattice value noise and its fractal sum, hashed from
//! integer coordinates (no tables), used for the skin texture and the background.

/// A small deterministic pseudo-random generator (xoshiro256**).
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        let mut st = seed;
        let s = [
            splitmix64(&mut st),
            splitmix64(&mut st),
            splitmix64(&mut st),
            splitmix64(&mut st),
        ];
        Rng { s }
    }

    /// An independent generator for one named stream of a seed (e.g. `"subject"`, 3).
    pub fn derive(seed: u64, label: &str, index: u64) -> Self {
        let mut h = 0xcbf2_9ce4_8422_2325u64; // FNV-1a
        for b in label.bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100_0000_01b3);
        }
        let mut st = seed ^ h.rotate_left(17) ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        Rng::new(splitmix64(&mut st))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// A standard normal deviate (Box-Muller, with `libm` for portable results).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * std::f64::consts::PI * u2)
    }

    /// An integer in `0..n` (`n > 0`; 0 for `n == 0`).
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 {
            return 0;
        }
        self.next_u64() % n
    }
}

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
    fn same_seed_same_numbers_and_streams_differ() {
        let a: Vec<u64> = (0..5).map(|_| Rng::new(7).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        let mut r1 = Rng::derive(7, "subject", 0);
        let mut r2 = Rng::derive(7, "subject", 1);
        assert_ne!(r1.next_u64(), r2.next_u64());
        // Golden values: pin the generator across versions and machines (the database's
        // bytes depend on it).
        let mut r = Rng::new(0);
        assert_eq!(r.next_u64(), 0x99ec_5f36_cb75_f2b4);
        assert_eq!(r.next_u64(), 0xbf6e_1f78_4956_452a);
        assert_eq!(hash2(3, -4, 5), 0.6718754022747951);
    }

    #[test]
    fn uniform_and_normal_moments() {
        let mut r = Rng::new(42);
        let n = 20000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let x = r.normal();
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "var {var}");
        let u: f64 = (0..n).map(|_| r.uniform()).sum::<f64>() / n as f64;
        assert!((u - 0.5).abs() < 0.01);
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
