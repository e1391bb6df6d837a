//! Error measures of a fit against the ground truth, their statistics and the
//! cumulative error distribution (see [`crate::eval`] for what each means); re-exported
//! by [`crate::eval`].

use std::fmt::Write as _;

use facecap_core::scheme::Scheme;
use facecap_core::shape::Shape2;
use nalgebra::Vector2;

use crate::error::{AamError, Result};

fn same_len(a: &Shape2, b: &Shape2) -> Result<()> {
    if a.len() != b.len() || a.is_empty() {
        return Err(AamError::Eval(format!(
            "shapes have {} and {} points",
            a.len(),
            b.len()
        )));
    }
    Ok(())
}

/// Mean point-to-point distance (both shapes in the same coordinates, usually pixels).
pub fn point_to_point(fit: &Shape2, truth: &Shape2) -> Result<f64> {
    same_len(fit, truth)?;
    Ok(fit
        .points
        .iter()
        .zip(&truth.points)
        .map(|(a, b)| (a - b).norm())
        .sum::<f64>()
        / fit.len() as f64)
}

fn point_segment(p: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    let d = b - a;
    let l2 = d.norm_squared();
    if l2 == 0.0 {
        return (p - a).norm();
    }
    let t = ((p - a).dot(&d) / l2).clamp(0.0, 1.0);
    (p - (a + d * t)).norm()
}

/// Mean point-to-curve distance: each fitted point to the ground truth's polyline of the
/// point's path (its segments `j → connects_to(j)` for every point `j` on the path).
/// A point alone on its path is measured to that point.
pub fn point_to_curve(fit: &Shape2, truth: &Shape2) -> Result<f64> {
    same_len(fit, truth)?;
    let n = truth.len();
    let mut total = 0.0;
    for (i, p) in fit.points.iter().enumerate() {
        let path = truth.info.get(i).map_or(0, |x| x.path);
        let mut best = (p - truth.points[i]).norm();
        for j in 0..n {
            let Some(info) = truth.info.get(j) else {
                continue;
            };
            if info.path != path || info.connects_to == j || info.connects_to >= n {
                continue;
            }
            best = best.min(point_segment(
                p,
                &truth.points[j],
                &truth.points[info.connects_to],
            ));
        }
        total += best;
    }
    Ok(total / n as f64)
}

/// Point-to-point error divided by the truth's normalisation distance (the scheme's
/// outer eye corners).
pub fn normalised_error(fit: &Shape2, truth: &Shape2, scheme: &Scheme) -> Result<f64> {
    let d = scheme.normalisation_distance(truth)?;
    Ok(point_to_point(fit, truth)? / d)
}

/// Summary statistics of a list of errors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// Number of values.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// Standard deviation (population).
    pub sd: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
}

/// Statistics of finite values (non-finite ones are ignored).
pub fn stats(values: &[f64]) -> Stats {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return Stats::default();
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let mean = v.iter().sum::<f64>() / n as f64;
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    Stats {
        n,
        mean,
        median,
        sd,
        min: v[0],
        max: v[n - 1],
    }
}

/// The fraction of values at most `threshold`.
pub fn fraction_below(values: &[f64], threshold: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.iter().filter(|&&v| v <= threshold).count() as f64 / values.len() as f64
}

/// A cumulative error distribution plot as SVG: for each named series, the fraction of
/// values at most `x`, for `x` from 0 to `x_max`.
pub fn ced_svg(series: &[(&str, &[f64])], x_label: &str, x_max: f64) -> String {
    let (w, h, ml, mb, mt, mr) = (640.0, 420.0, 60.0, 50.0, 20.0, 20.0);
    let pw = w - ml - mr;
    let ph = h - mt - mb;
    let x_max = if x_max > 0.0 { x_max } else { 1.0 };
    let colours = [
        "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
    ];
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\">"
    );
    let _ = writeln!(s, "<rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>");
    for k in 0..=10 {
        let fx = ml + pw * k as f64 / 10.0;
        let fy = mt + ph * (1.0 - k as f64 / 10.0);
        let _ = writeln!(
            s,
            "<line x1=\"{fx:.1}\" y1=\"{mt}\" x2=\"{fx:.1}\" y2=\"{:.1}\" stroke=\"#ddd\"/><line x1=\"{ml}\" y1=\"{fy:.1}\" x2=\"{:.1}\" y2=\"{fy:.1}\" stroke=\"#ddd\"/>",
            mt + ph,
            ml + pw
        );
        let _ = writeln!(
            s,
            "<text x=\"{fx:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{:.3}</text><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{:.1}</text>",
            mt + ph + 16.0,
            x_max * k as f64 / 10.0,
            ml - 6.0,
            fy + 4.0,
            k as f64 / 10.0
        );
    }
    let _ = writeln!(
        s,
        "<rect x=\"{ml}\" y=\"{mt}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/>"
    );
    let _ = writeln!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
        ml + pw / 2.0,
        h - 10.0,
        xml_escape(x_label)
    );
    let _ = writeln!(
        s,
        "<text transform=\"translate(16 {:.1}) rotate(-90)\" text-anchor=\"middle\">fraction of fits</text>",
        mt + ph / 2.0
    );
    for (k, (name, values)) in series.iter().enumerate() {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len().max(1) as f64;
        let mut pts = vec![format!("{ml:.1},{:.1}", mt + ph)];
        for (i, &x) in v.iter().enumerate() {
            let xc = (x / x_max).min(1.0);
            let px = ml + pw * xc;
            let y0 = mt + ph * (1.0 - i as f64 / n);
            let y1 = mt + ph * (1.0 - (i + 1) as f64 / n);
            pts.push(format!("{px:.1},{y0:.1}"));
            pts.push(format!("{px:.1},{y1:.1}"));
            if x > x_max {
                break;
            }
        }
        if v.last().is_some_and(|&x| x <= x_max) {
            pts.push(format!("{:.1},{:.1}", ml + pw, mt));
        }
        let c = colours[k % colours.len()];
        let _ = writeln!(
            s,
            "<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"2\" points=\"{}\"/>",
            pts.join(" ")
        );
        let ly = mt + 16.0 + 16.0 * k as f64;
        let _ = writeln!(
            s,
            "<line x1=\"{:.1}\" y1=\"{ly:.1}\" x2=\"{:.1}\" y2=\"{ly:.1}\" stroke=\"{c}\" stroke-width=\"2\"/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
            ml + pw - 200.0,
            ml + pw - 180.0,
            ml + pw - 175.0,
            ly + 4.0,
            xml_escape(name)
        );
    }
    s.push_str("</svg>\n");
    s
}

fn xml_escape(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
