//! Build settings of an appearance model, with their defaults.
//!
//! Every option of `aam-build` lives in [`BuildSettings`]; it reads from a TOML file
//! (the role of AAM-API's `.acf` files; unknown keys are refused) and is stored in the
//! `.amf` so that `aam-build describe` can print how a model was built. Defaults follow
//! AAM-API where it has one and are otherwise the best measured on real faces
//! (BENCHMARKS.md).
//!
//! ```toml
//! shape_variance = 0.95        # fraction of shape variance kept
//! texture_variance = 0.95
//! combined_variance = 0.95
//! reference_width = 90         # level-0 reference frame width, pixels
//! levels = 4                   # pyramid levels (one model per level)
//! region = "shape"             # "shape" (holes removed) or "convex-hull"
//! channels = "edge"            # or "grey", "rgb" (three values per texture pixel)
//! face_width = 90.0            # training faces rescaled to this width (0: as they are)
//! mirror = "auto"              # also the mirror images: "auto", "always", "never"
//! loss_folds = 5               # cross-validation of the loss test by person (0: none)
//! normalisation = "standardise"     # or "align-to-mean" (AAM-API)
//! prediction = "jacobian"      # or "regression"
//! [displacements]
//! combined_sd = [-0.5, -0.25, 0.25, 0.5]
//! x_fraction = [-0.1, -0.05, -0.025, 0.025, 0.05, 0.1]
//! y_fraction = [-0.15, -0.1, -0.05, -0.025, 0.025, 0.05, 0.1, 0.15]
//! scale = [0.9, 0.95, 1.05, 1.1]
//! rotation_deg = [-5.0, -2.5, 2.5, 5.0]
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{AamError, Result};
pub use crate::pyramid::TextureChannels;
use crate::texture::TextureNormalisation;

/// Which pixels make up the texture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TextureRegion {
    /// The Delaunay triangles of the mean shape minus those inside hole paths
    /// (AAM-API's default), or the given triangulation.
    #[default]
    Shape,
    /// Every Delaunay triangle: the convex hull of the mean shape.
    ConvexHull,
}

/// How the parameter-prediction matrix is learnt from the displacement experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PredictionMethod {
    /// The mean Jacobian `G` of the texture difference with respect to each parameter,
    /// estimated from the experiments by a least-squares slope per parameter, and
    /// `R = (GᵀG)⁻¹Gᵀ` (Cootes, Edwards and Taylor 2001; thesis section 10.3).
    #[default]
    Jacobian,
    /// Multivariate least-squares regression of the displacements on the texture
    /// differences (thesis section 4.5.1), solved in the subspace spanned by the mean
    /// Jacobian's columns (a principal-component-style regression: the full
    /// `n_pixels × n_pixels` system is neither formable nor determined).
    Regression,
}

/// The largest reference frame width [`BuildSettings::validate`] takes.
pub const MAX_REFERENCE_WIDTH: usize = 512;

facecap_core::with_defaults! {
    /// The displacement experiments of parameter prediction.
    ///
    /// AAM-API's defaults were the starting point (combined ±0.25, ±0.5 sd; x, y ±5, 10, 15,
    /// 20%; scale 0.85-1.15; rotation ±5, ±10°). On IMM (leave one person out, perturbed
    /// starts) smaller pose displacements predict better, because the texture response
    /// saturates beyond about 10% of the face: x ±2.5, 5, 10%; y ±2.5, 5, 10, 15% (the
    /// larger y steps help starts below the face, where the brows can lock onto the eyes);
    /// scale 0.9-1.1; rotation ±2.5, ±5°. Mean point-to-point error 5.0 → 4.5 px with the
    /// other settings equal (see BENCHMARKS.md).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    pub struct Displacements {
        /// Combined-parameter displacements, in standard deviations of the mode.
        pub combined_sd: Vec<f64> = vec![-0.5, -0.25, 0.25, 0.5],
        /// x translations, as fractions of the reference frame width.
        pub x_fraction: Vec<f64> = vec![-0.1, -0.05, -0.025, 0.025, 0.05, 0.1],
        /// y translations, as fractions of the reference frame height.
        pub y_fraction: Vec<f64> = vec![-0.15, -0.1, -0.05, -0.025, 0.025, 0.05, 0.1, 0.15],
        /// Scale factors.
        pub scale: Vec<f64> = vec![0.9, 0.95, 1.05, 1.1],
        /// In-plane rotations, degrees.
        pub rotation_deg: Vec<f64> = vec![-5.0, -2.5, 2.5, 5.0],
    }
}

/// Whether to train on mirror images too ([`BuildSettings::mirror`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mirror {
    /// When the landmarks pair up left to right (every built-in scheme does).
    #[default]
    Auto,
    /// Always; a build whose landmarks do not pair up fails.
    Always,
    /// Never.
    Never,
}

facecap_core::with_defaults! {
    /// Every setting of a model build (see the module documentation for the TOML form).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    pub struct BuildSettings {
        /// Fraction of the shape variance the shape model keeps. Default 0.95.
        pub shape_variance: f64 = 0.95,
        /// Fraction of the texture variance the texture model keeps. Default 0.95.
        pub texture_variance: f64 = 0.95,
        /// Fraction of the combined variance the combined model keeps. Default 0.95.
        pub combined_variance: f64 = 0.95,
        /// Width of the level-0 reference frame in pixels (the mean shape is scaled to fit
        /// it with a one-pixel margin). Default 90 (about 6,000 pixels for a face).
        pub reference_width: usize = 90,
        /// Pyramid levels, one model each. Default 4.
        pub levels: usize = 4,
        /// The texture region. Default [`TextureRegion::Shape`].
        pub region: TextureRegion = TextureRegion::Shape,
        /// Grey, RGB or edge-feature textures. Default [`TextureChannels::Edge`] (see
        /// [`crate::pyramid`]; BENCHMARKS.md compares them on IMM and a real video).
        pub channels: TextureChannels = TextureChannels::Edge,
        /// A triangulation file (0-based triangles, one per line) instead of Delaunay.
        pub triangulation: Option<PathBuf> = None,
        /// Photometric normalisation. Default [`TextureNormalisation::Standardise`]
        /// (see [`crate::texture`] for why).
        pub normalisation: TextureNormalisation = TextureNormalisation::Standardise,
        /// Parameter prediction. Default [`PredictionMethod::Jacobian`].
        pub prediction: PredictionMethod = PredictionMethod::Jacobian,
        /// The displacement experiments.
        pub displacements: Displacements = Displacements::default(),
        /// Use at most this many training images for the displacement experiments
        /// (evenly spread; 0 = all). Default 0.
        pub max_experiment_images: usize = 0,
        /// The landmark scheme (builtin name or file), stored for evaluation. Default none.
        pub scheme: Option<String> = None,
        /// Generalised Procrustes iterations. Default 100.
        pub gpa_iterations: usize = 100,
        /// Train on every image and its mirror image too (left and right swapped through
        /// the landmarks' symmetry: the scheme's left/right names
        /// ([`facecap_core::scheme::Scheme::mirror`]), else the mean shape's geometry
        /// ([`facecap_core::shape::mirror_correspondence`])): twice the faces for the texture
        /// model, a symmetric shape model; the copies share the originals' pixels. Default
        /// [`Mirror::Auto`].
        pub mirror: Mirror = Mirror::Auto,
        /// Rescale every training image so that its face (the landmarks' bounding-box width)
        /// is this many pixels wide, cropped to the face with a margin of its size on each
        /// side (0: the images as they are). The tracker fits faces of other sizes on views
        /// scaled to the training size ([`crate::track::TrackSettings::rescale_beyond`]).
        /// Default 90 (see BENCHMARKS.md: on the IMM faces, 280 pixels wide in their images,
        /// this beats the full resolution and is three times faster).
        pub face_width: f64 = 90.0,
        /// Measure how the face detector's boxes sit on the training faces
        /// ([`crate::detection`]). Default true.
        pub detector_calibration: bool = true,
        /// Folds of the loss test's cross-validation ([`crate::quality`]); 0 = no
        /// calibration (the test then uses values measured on IMM). Default 5.
        pub loss_folds: usize = 5,
        /// The person of a training image is its file name up to this string (IMM's
        /// `01_03.asf` and face-synth's `s02_anger.left.asf` say `_`); the loss test is
        /// cross-validated by person. Empty: every image its own person. Default `_`.
        pub person_separator: String = "_".into(),
    }
}

impl BuildSettings {
    /// Settings from TOML text; `origin` names the source in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self> {
        let s: BuildSettings =
            toml::from_str(text).map_err(|e| AamError::Settings(format!("{origin}: {e}")))?;
        s.validate()?;
        Ok(s)
    }

    /// The settings stored in an `.amf`: as [`BuildSettings::from_toml_str`], but keys a
    /// model written before they existed lacks take the value that reproduces how it was
    /// built (no face rescaling, no mirroring, no calibration), not today's default.
    pub fn from_model_toml(text: &str, origin: &str) -> Result<Self> {
        let mut v: toml::Table =
            toml::from_str(text).map_err(|e| AamError::Settings(format!("{origin}: {e}")))?;
        for (k, legacy) in [
            ("face_width", toml::Value::Float(0.0)),
            ("mirror", toml::Value::String("never".into())),
            ("loss_folds", toml::Value::Integer(0)),
            ("detector_calibration", toml::Value::Boolean(false)),
        ] {
            v.entry(k).or_insert(legacy);
        }
        let s: BuildSettings = v
            .try_into()
            .map_err(|e: toml::de::Error| AamError::Settings(format!("{origin}: {e}")))?;
        s.validate()?;
        Ok(s)
    }

    /// Settings from a TOML file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| AamError::io(path, e))?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// The settings as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# settings not serialisable: {e}\n"))
    }

    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        let frac = |name: &str, v: f64| {
            if v > 0.0 && v <= 1.0 {
                Ok(())
            } else {
                Err(AamError::Settings(format!(
                    "{name} = {v} must be in (0, 1]"
                )))
            }
        };
        frac("shape_variance", self.shape_variance)?;
        frac("texture_variance", self.texture_variance)?;
        frac("combined_variance", self.combined_variance)?;
        // Beyond 512 pixels (32 times the default's samples) a model's texture matrices
        // outgrow a workstation's memory (4096 with 6 levels took 3.5 GB on 10 images).
        if !(8..=MAX_REFERENCE_WIDTH).contains(&self.reference_width) {
            return Err(AamError::Settings(format!(
                "reference_width = {} must be in 8..={MAX_REFERENCE_WIDTH}",
                self.reference_width
            )));
        }
        if !(1..=6).contains(&self.levels) {
            return Err(AamError::Settings(format!(
                "levels = {} must be in 1..=6",
                self.levels
            )));
        }
        if (self.reference_width >> (self.levels - 1)) < 8 {
            return Err(AamError::Settings(format!(
                "reference_width {} is too small for {} levels (the coarsest frame would be under 8 pixels wide)",
                self.reference_width, self.levels
            )));
        }
        let f = self.face_width;
        if !(f == 0.0 || (f.is_finite() && (16.0..=4096.0).contains(&f))) {
            return Err(AamError::Settings(format!(
                "face_width = {f} must be 0 (no rescaling) or in 16..=4096 pixels"
            )));
        }
        if self.loss_folds > 100 {
            return Err(AamError::Settings(format!(
                "loss_folds = {} must be at most 100",
                self.loss_folds
            )));
        }
        if self.gpa_iterations == 0 {
            return Err(AamError::Settings(
                "gpa_iterations must be at least 1".into(),
            ));
        }
        let d = &self.displacements;
        let finite = |name: &str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(AamError::Settings(format!(
                    "displacements.{name} has a non-finite value"
                )))
            }
        };
        finite("combined_sd", &d.combined_sd)?;
        finite("x_fraction", &d.x_fraction)?;
        finite("y_fraction", &d.y_fraction)?;
        finite("scale", &d.scale)?;
        finite("rotation_deg", &d.rotation_deg)?;
        if d.scale.iter().any(|&s| s <= 0.0) {
            return Err(AamError::Settings(
                "displacements.scale must be positive".into(),
            ));
        }
        let nonzero = |v: &[f64], zero: f64| v.iter().any(|&x| (x - zero).abs() > 1e-12);
        if !(nonzero(&d.x_fraction, 0.0)
            && nonzero(&d.y_fraction, 0.0)
            && (nonzero(&d.scale, 1.0) || nonzero(&d.rotation_deg, 0.0)))
        {
            return Err(AamError::Settings(
                "displacements: x, y and scale or rotation each need a non-zero displacement"
                    .into(),
            ));
        }
        if !nonzero(&d.combined_sd, 0.0) {
            return Err(AamError::Settings(
                "displacements.combined_sd needs a non-zero displacement".into(),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_of_older_models_keep_how_they_were_built() {
        // A model written before face rescaling, mirroring and the calibrations.
        let old = "levels = 3\nchannels = \"grey\"\nreference_width = 120\n";
        let s = BuildSettings::from_model_toml(old, "m.amf").unwrap();
        assert_eq!(
            (s.face_width, s.mirror, s.loss_folds),
            (0.0, Mirror::Never, 0)
        );
        assert!(!s.detector_calibration);
        // New models round-trip.
        let d = BuildSettings::default();
        assert_eq!(
            BuildSettings::from_model_toml(&d.to_toml(), "n.amf").unwrap(),
            d
        );
        assert!(BuildSettings::from_model_toml("face_width = 3.0\n", "x").is_err());
    }

    #[test]
    fn toml_round_trip_and_errors() {
        let s = BuildSettings::default();
        let back = BuildSettings::from_toml_str(&s.to_toml(), "x").unwrap();
        assert_eq!(back, s);
        let s2 =
            BuildSettings::from_toml_str("levels = 2\nprediction = \"regression\"\n", "c").unwrap();
        assert_eq!(s2.levels, 2);
        assert_eq!(s2.prediction, PredictionMethod::Regression);
        let e = BuildSettings::from_toml_str("levles = 2\n", "cfg.toml").unwrap_err();
        assert!(
            e.to_string().contains("cfg.toml") && e.to_string().contains("levles"),
            "{e}"
        );
        let e = BuildSettings::from_toml_str("shape_variance = 1.5\n", "c").unwrap_err();
        assert!(e.to_string().contains("shape_variance"), "{e}");
        // A reference frame too large for memory (4096 took 3.5 GB) is refused.
        let e = BuildSettings::from_toml_str("reference_width = 4096\n", "c").unwrap_err();
        assert!(e.to_string().contains("must be in 8..=512"), "{e}");
        assert!(BuildSettings::from_toml_str("reference_width = 512\n", "c").is_ok());
    }
}
