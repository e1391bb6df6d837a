//! Small dense kernels of the fitting loop, written so the compiler vectorises them.

/// The dot product of two f32 slices (over the shorter length), with eight partial sums.
#[inline(always)]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s: f32 = acc.iter().sum();
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// `out = M v` for a row-major `out.len() × v.len()` matrix `m` (wide where the CPU
/// has it, [`facecap_core::cpu::fast`]).
#[inline]
pub fn matvec(m: &[f32], v: &[f32], out: &mut [f32]) {
    facecap_core::cpu::fast(
        #[inline(always)]
        || {
            let n = v.len();
            for (i, o) in out.iter_mut().enumerate() {
                *o = dot(&m[i * n..(i + 1) * n], v);
            }
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_and_matvec() {
        let a: Vec<f32> = (0..19).map(|i| i as f32).collect();
        let b: Vec<f32> = (0..19).map(|i| (i % 3) as f32).collect();
        let want: f32 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert_eq!(dot(&a, &b), want);
        let m = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let mut out = [0.0; 2];
        matvec(&m, &[1.0, 0.0, -1.0], &mut out);
        assert_eq!(out, [-2.0, -2.0]);
    }
}
