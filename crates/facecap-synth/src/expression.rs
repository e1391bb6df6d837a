//! Expressions as blendshape recipes built from FACS action units.
//!
//! The six universal expressions follow the EMFACS prototypes (Ekman and Friesen's
//! Facial Action Coding System; the prototype combinations as listed e.g. by Matsumoto and
//! Ekman): happiness AU6+12, sadness AU1+4+15(+17), surprise AU1+2+5+26, fear
//! AU1+2+4+5+7+20+26, anger AU4+5+7+23/24, disgust AU9+10+15+16. Each action unit is
//! turned into ARKit-style blendshape weights with the table of the ICT-FaceKit README
//! (e.g. AU12 "lip corner puller" = `mouthSmile_L + mouthSmile_R`). AU26 (jaw drop) and
//! AU23 (lip tightener) are not in that table; they map to `jawOpen` (half weight) and
//! `mouthPress_L/R`. Both heads (procedural and ICT) take these weights; a head ignores the
//! names it does not have.

use std::collections::BTreeMap;

use facecap_core::rng::Rng;

/// The neutral face and the six universal expressions.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Expression {
    Neutral,
    Happiness,
    Sadness,
    Fear,
    Anger,
    Surprise,
    Disgust,
}

/// Blendshape weights by name.
pub type Weights = BTreeMap<String, f64>;

impl Expression {
    /// All seven, neutral first.
    pub const ALL: [Expression; 7] = [
        Expression::Neutral,
        Expression::Happiness,
        Expression::Sadness,
        Expression::Fear,
        Expression::Anger,
        Expression::Surprise,
        Expression::Disgust,
    ];

    /// Lower-case name (`"happiness"`).
    pub fn name(self) -> &'static str {
        match self {
            Expression::Neutral => "neutral",
            Expression::Happiness => "happiness",
            Expression::Sadness => "sadness",
            Expression::Fear => "fear",
            Expression::Anger => "anger",
            Expression::Surprise => "surprise",
            Expression::Disgust => "disgust",
        }
    }

    /// Parses a name as written by [`Expression::name`].
    pub fn from_name(s: &str) -> Option<Expression> {
        Expression::ALL.iter().copied().find(|e| e.name() == s)
    }

    /// The action units of the prototype and their intensities (0..1).
    pub fn action_units(self) -> &'static [(u32, f64)] {
        match self {
            Expression::Neutral => &[],
            Expression::Happiness => &[(6, 0.7), (12, 1.0)],
            Expression::Sadness => &[(1, 0.9), (4, 0.5), (15, 0.8), (17, 0.3)],
            Expression::Fear => &[
                (1, 0.9),
                (2, 0.6),
                (4, 0.5),
                (5, 0.9),
                (7, 0.3),
                (20, 0.8),
                (26, 0.4),
            ],
            Expression::Anger => &[(4, 1.0), (5, 0.4), (7, 0.7), (23, 0.6), (24, 0.6)],
            Expression::Surprise => &[(1, 1.0), (2, 1.0), (5, 0.7), (26, 1.0)],
            Expression::Disgust => &[(9, 1.0), (10, 0.6), (15, 0.4), (16, 0.3)],
        }
    }

    /// Blendshape weights at the given strength (1 = the prototype; weights are clamped
    /// to [0, 1]).
    pub fn weights(self, strength: f64) -> Weights {
        let mut w = Weights::new();
        for &(au, k) in self.action_units() {
            for &(name, f) in au_blendshapes(au) {
                let e = w.entry(name.to_string()).or_insert(0.0);
                *e = (*e + k * f * strength).clamp(0.0, 1.0);
            }
        }
        w
    }
}

/// The blendshapes of a FACS action unit (ICT-FaceKit's table, plus AU23 and AU26), with a
/// factor each.
pub fn au_blendshapes(au: u32) -> &'static [(&'static str, f64)] {
    match au {
        1 => &[("browInnerUp_L", 1.0), ("browInnerUp_R", 1.0)],
        2 => &[("browOuterUp_L", 1.0), ("browOuterUp_R", 1.0)],
        4 => &[("browDown_L", 1.0), ("browDown_R", 1.0)],
        5 => &[("eyeWide_L", 1.0), ("eyeWide_R", 1.0)],
        6 => &[("cheekSquint_L", 1.0), ("cheekSquint_R", 1.0)],
        7 => &[("eyeSquint_L", 1.0), ("eyeSquint_R", 1.0)],
        9 => &[("noseSneer_L", 1.0), ("noseSneer_R", 1.0)],
        10 => &[("mouthShrugUpper", 1.0)],
        11 => &[("mouthUpperUp_L", 1.0), ("mouthUpperUp_R", 1.0)],
        12 => &[("mouthSmile_L", 1.0), ("mouthSmile_R", 1.0)],
        14 => &[("mouthDimple_L", 1.0), ("mouthDimple_R", 1.0)],
        15 => &[("mouthFrown_L", 1.0), ("mouthFrown_R", 1.0)],
        16 => &[("mouthLowerDown_L", 1.0), ("mouthLowerDown_R", 1.0)],
        17 => &[("mouthShrugLower", 1.0)],
        18 => &[("mouthPucker", 1.0)],
        20 => &[("mouthStretch_L", 1.0), ("mouthStretch_R", 1.0)],
        22 => &[("mouthFunnel", 1.0)],
        23 => &[("mouthPress_L", 0.5), ("mouthPress_R", 0.5)],
        24 => &[("mouthPress_L", 1.0), ("mouthPress_R", 1.0)],
        26 => &[("jawOpen", 0.5)],
        27 => &[("jawOpen", 1.0)],
        28 => &[("mouthRollLower", 1.0), ("mouthRollUpper", 1.0)],
        29 => &[("jawForward", 1.0)],
        33 => &[("cheekPuff_L", 1.0), ("cheekPuff_R", 1.0)],
        45 => &[("eyeBlink_L", 1.0), ("eyeBlink_R", 1.0)],
        _ => &[],
    }
}

/// A random mixture for training variety: one or two expressions at random strengths,
/// plus small random activations of a few single blendshapes (asymmetry).
pub fn random_mixture(rng: &mut Rng) -> Weights {
    let a = Expression::ALL[1 + rng.below(6) as usize];
    let mut w = a.weights(rng.range(0.3, 1.0));
    if rng.uniform() < 0.5 {
        let b = Expression::ALL[1 + rng.below(6) as usize];
        for (k, v) in b.weights(rng.range(0.1, 0.5)) {
            let e = w.entry(k).or_insert(0.0);
            *e = (*e + v).min(1.0);
        }
    }
    const EXTRA: [&str; 8] = [
        "mouthSmile_L",
        "mouthSmile_R",
        "browInnerUp_L",
        "browOuterUp_R",
        "jawOpen",
        "eyeBlink_L",
        "mouthFrown_R",
        "mouthPucker",
    ];
    for _ in 0..2 {
        let n = EXTRA[rng.below(EXTRA.len() as u64) as usize];
        let e = w.entry(n.to_string()).or_insert(0.0);
        *e = (*e + rng.range(0.0, 0.3)).min(1.0);
    }
    w
}

/// Linear blend of two weight sets (`t` = 0 gives `a`).
pub fn blend(a: &Weights, b: &Weights, t: f64) -> Weights {
    let mut out = Weights::new();
    for k in a.keys().chain(b.keys()) {
        let va = a.get(k).copied().unwrap_or(0.0);
        let vb = b.get(k).copied().unwrap_or(0.0);
        out.insert(k.clone(), va + (vb - va) * t);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recipes_follow_the_au_table() {
        let h = Expression::Happiness.weights(1.0);
        assert_eq!(h["mouthSmile_L"], 1.0);
        assert!((h["cheekSquint_R"] - 0.7).abs() < 1e-12);
        let s = Expression::Surprise.weights(0.5);
        assert!((s["jawOpen"] - 0.25).abs() < 1e-12);
        assert!(Expression::Neutral.weights(1.0).is_empty());
        assert_eq!(Expression::from_name("disgust"), Some(Expression::Disgust));
        let b = blend(&Weights::new(), &h, 0.5);
        assert!((b["mouthSmile_R"] - 0.5).abs() < 1e-12);
    }
}
