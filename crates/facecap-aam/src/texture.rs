//! Photometric normalisation of texture vectors.
//!
//! A texture sampled from an image depends on the lighting and the camera gain as much
//! as on the face. As in Cootes, Edwards and Taylor (1998/2001, "Active appearance
//! models") and Stegmann's AAM-API, each texture is mapped to a standard by an offset
//! and a scale before it is modelled or compared: `g' = (g - β·1) / α`.
//!
//! * [`TextureNormalisation::Standardise`] (the default): `β` is the mean of `g` and `α`
//!   its standard deviation, so `g'` has zero mean and unit variance.
//! * [`TextureNormalisation::AlignToMean`] (AAM-API's choice): `β` is the
//!   mean of `g` and `α = (g - β·1) · ḡ / n`, the projection onto the mean texture `ḡ`
//!   (itself zero-mean and unit-variance, so `ḡ·ḡ = n`). Training textures are aligned
//!   iteratively ([`align_training_textures`]): standardise all, take the mean,
//!   standardise it, align every texture to it, re-estimate the mean, until the mean
//!   stops moving. At fit time the image texture is aligned to the model's mean. When
//!   `α` is not clearly positive (a texture nearly orthogonal to the mean, as under a
//!   very bad fit), standardisation is used instead so the scale never explodes.
//!
//! Why standardisation is the default: with alignment to the mean, the error of a bad
//! fit can be lowered by moving the shape where the image texture projects weakly onto
//! the mean (`α` small makes `g'` large but also the model reconstruction follows it),
//! and on IMM (leave one person out, perturbed starts) 3% of the fits diverged (mean
//! error 8.5 px, worst 131 px); with standardisation none did (mean 5.0 px, worst 25 px),
//! other settings equal. The training textures are still iteratively aligned when
//! `AlignToMean` is chosen.

use serde::{Deserialize, Serialize};

/// How textures are normalised (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TextureNormalisation {
    /// Zero mean, unit variance.
    #[default]
    Standardise,
    /// Zero mean, scaled by the projection onto the mean texture (AAM-API).
    AlignToMean,
}

/// Mean and standard deviation of a slice (population variance); `(0, 0)` when empty.
pub fn mean_sd(g: &[f32]) -> (f64, f64) {
    if g.is_empty() {
        return (0.0, 0.0);
    }
    let n = g.len() as f64;
    let mean = g.iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = g.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// Standardises `g` in place to zero mean and unit variance. A constant texture becomes
/// all zeros. Returns `(β, α)`.
pub fn standardise(g: &mut [f32]) -> (f64, f64) {
    if g.is_empty() {
        return (0.0, 0.0);
    }
    // One pass for the sums (eight f32 lanes, shifted by the first value against
    // cancellation, accumulated into f64 per block), one for the scaling.
    let shift = g[0];
    let (mut s, mut ss) = (0.0f64, 0.0f64);
    for block in g.chunks(1024) {
        let (mut a, mut b) = ([0.0f32; 8], [0.0f32; 8]);
        let ch = block.chunks_exact(8);
        let rem = ch.remainder();
        for x in ch {
            for k in 0..8 {
                let d = x[k] - shift;
                a[k] += d;
                b[k] += d * d;
            }
        }
        for &x in rem {
            let d = x - shift;
            a[0] += d;
            b[0] += d * d;
        }
        s += a.iter().map(|&v| v as f64).sum::<f64>();
        ss += b.iter().map(|&v| v as f64).sum::<f64>();
    }
    let n = g.len() as f64;
    let m = s / n;
    let var = (ss / n - m * m).max(0.0);
    let mean = shift as f64 + m;
    let sd = var.sqrt();
    let inv = if sd > 1e-12 { (1.0 / sd) as f32 } else { 0.0 };
    let mf = mean as f32;
    for v in g.iter_mut() {
        *v = (*v - mf) * inv;
    }
    (mean, sd)
}

/// Aligns `g` in place to a zero-mean, unit-variance `mean_texture`:
/// `g' = (g - β) / α` with `β = mean(g)`, `α = (g - β)·ḡ / n`. Falls back on
/// [`standardise`] when `α` is below a tenth of `g`'s standard deviation. Returns
/// `(β, α)` as used.
pub fn align_to_mean(g: &mut [f32], mean_texture: &[f32]) -> (f64, f64) {
    let (beta, sd) = mean_sd(g);
    let n = g.len().min(mean_texture.len());
    if n == 0 {
        return (beta, 0.0);
    }
    let dot: f64 = g
        .iter()
        .zip(mean_texture)
        .map(|(&a, &m)| (a as f64 - beta) * m as f64)
        .sum();
    let alpha = dot / n as f64;
    if !alpha.is_finite() || alpha <= 0.1 * sd {
        return standardise(g);
    }
    let inv = 1.0 / alpha;
    for v in g.iter_mut() {
        *v = ((*v as f64 - beta) * inv) as f32;
    }
    (beta, alpha)
}

/// Normalises `g` in place by `method` (`mean_texture` is used by
/// [`TextureNormalisation::AlignToMean`]).
pub fn normalise(g: &mut [f32], method: TextureNormalisation, mean_texture: &[f32]) {
    match method {
        TextureNormalisation::Standardise => {
            standardise(g);
        }
        TextureNormalisation::AlignToMean => {
            align_to_mean(g, mean_texture);
        }
    }
}

/// Normalises a set of training textures in place and returns their mean texture
/// (zero mean, unit variance).
///
/// With [`TextureNormalisation::AlignToMean`] the textures are aligned to the mean
/// iteratively (at most `max_iterations` rounds, stopping when the mean moves by less
/// than `1e-7` per sample, RMS).
pub fn align_training_textures(
    textures: &mut [Vec<f32>],
    method: TextureNormalisation,
    max_iterations: usize,
) -> Vec<f32> {
    for g in textures.iter_mut() {
        standardise(g);
    }
    let n = textures.first().map_or(0, |g| g.len());
    let mean_of = |ts: &[Vec<f32>]| -> Vec<f32> {
        let mut m = vec![0.0f64; n];
        for g in ts {
            for (a, &v) in m.iter_mut().zip(g) {
                *a += v as f64;
            }
        }
        let k = ts.len().max(1) as f64;
        let mut m: Vec<f32> = m.into_iter().map(|v| (v / k) as f32).collect();
        standardise(&mut m);
        m
    };
    let mut mean = mean_of(textures);
    if method == TextureNormalisation::Standardise {
        return mean;
    }
    let standardised: Vec<Vec<f32>> = textures.to_vec();
    for _ in 0..max_iterations {
        for (g, s) in textures.iter_mut().zip(&standardised) {
            g.copy_from_slice(s);
            align_to_mean(g, &mean);
        }
        let next = mean_of(textures);
        let change = (next
            .iter()
            .zip(&mean)
            .map(|(a, b)| ((a - b) as f64).powi(2))
            .sum::<f64>()
            / n.max(1) as f64)
            .sqrt();
        mean = next;
        if change < 1e-7 {
            break;
        }
    }
    // Final alignment to the returned mean.
    for (g, s) in textures.iter_mut().zip(&standardised) {
        g.copy_from_slice(s);
        align_to_mean(g, &mean);
    }
    mean
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standardise_gives_zero_mean_unit_variance() {
        let mut g = vec![1.0, 2.0, 3.0, 6.0];
        standardise(&mut g);
        let (m, s) = mean_sd(&g);
        assert!(m.abs() < 1e-6 && (s - 1.0).abs() < 1e-6);
        let mut c = vec![5.0; 4];
        standardise(&mut c);
        assert_eq!(c, vec![0.0; 4]);
    }

    #[test]
    fn alignment_removes_gain_and_offset() {
        let mut mean = vec![0.0f32, 1.0, 4.0, 2.0, -1.0];
        standardise(&mut mean);
        // An affinely transformed copy of the mean aligns back onto it exactly.
        let mut g: Vec<f32> = mean.iter().map(|v| 3.0 * v + 40.0).collect();
        let (beta, alpha) = align_to_mean(&mut g, &mean);
        assert!((beta - 40.0).abs() < 1e-5 && (alpha - 3.0).abs() < 1e-5);
        for (a, b) in g.iter().zip(&mean) {
            assert!((a - b).abs() < 1e-5);
        }
        // A texture anti-correlated with the mean is standardised instead.
        let mut h: Vec<f32> = mean.iter().map(|v| -v).collect();
        let (_, a) = align_to_mean(&mut h, &mean);
        assert!(a > 0.9);
    }

    #[test]
    fn training_alignment_recovers_common_texture() {
        let base = [0.0f32, 1.0, 4.0, 2.0, -1.0, 3.0];
        let mut ts: Vec<Vec<f32>> = (0..5)
            .map(|i| {
                base.iter()
                    .map(|v| (1.0 + i as f32) * v + 10.0 * i as f32)
                    .collect()
            })
            .collect();
        let mean = align_training_textures(&mut ts, TextureNormalisation::AlignToMean, 20);
        let mut expect = base.to_vec();
        standardise(&mut expect);
        for t in &ts {
            for (a, b) in t.iter().zip(&expect) {
                assert!((a - b).abs() < 1e-4, "{a} {b}");
            }
        }
        for (a, b) in mean.iter().zip(&expect) {
            assert!((a - b).abs() < 1e-5);
        }
    }
}
