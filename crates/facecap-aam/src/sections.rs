//! The appearance model's `.amf` sections (kind `AAM`): writing and reading them.
//!
//! # Sections
//! | tag | content |
//! |---|---|
//! | `SETTINGS` | the [`BuildSettings`] as TOML text |
//! | `TRAINING` | count, then per example: shape file name, image width, height |
//! | `SHAPE` | point count, depth flag, per-point path/type/connects-from/connects-to, triangulation, shape PCA (mean, components column-major, eigenvalues, total variance), mean training pose, reference extent |
//! | `LEVEL0`… | per level: level index, frame width/height and points, texture PCA (dimension: frame pixels × channels, RGB interleaved per pixel), mean texture (f32), combined PCA, weight `r`, prediction matrix `R` (f32, row-major, `(n_c + 4) × n_samples`), mean training fit error, prediction diagnostics |
//!
//! Everything else the fitter uses (the `c → shape` and `c → texture` matrices) is
//! derived from these sections when the file is read.

use std::path::Path;

use facecap_core::pca::Pca;
use facecap_core::shape::{Coordinates, PointInfo, PointType, Shape2};
use facecap_core::triangulation::Triangulation;
use facecap_core::warp::ReferenceFrame;
use nalgebra::{DMatrix, DVector, Vector2};

use crate::amf::{ByteReader, ByteWriter, Container};
use crate::calibration::{BoxCalibration, LossCalibration};
use crate::error::Result;
use crate::model::{
    AMF_KIND, AamModel, LevelModel, Pose, PredictionCheck, ShapeModel, TrainingRecord,
};
use crate::settings::BuildSettings;

impl AamModel {
    /// Writes the model as an `.amf` file (atomically), after checking that what is written
    /// reads back: a model whose numbers a reader refuses (non-finite values from absurd
    /// training data) is an error here, and nothing is written.
    pub fn save(&self, path: &Path) -> Result<()> {
        let c = self.to_container();
        Self::from_container(&c, path).map_err(|e| {
            crate::error::AamError::Training(format!(
                "the model for {} would not read back, not written: {e}",
                path.display()
            ))
        })?;
        Ok(c.write(path)?)
    }

    /// Reads a model from an `.amf` file.
    pub fn load(path: &Path) -> Result<Self> {
        let c = Container::read(path, AMF_KIND)?;
        Self::from_container(&c, path)
    }

    /// The model as a container.
    pub fn to_container(&self) -> Container {
        let mut c = Container::new(AMF_KIND);
        let mut w = ByteWriter::new();
        w.str(&self.settings.to_toml());
        c.push("SETTINGS", w.into_bytes());
        let mut w = ByteWriter::new();
        w.usize(self.training.len());
        for t in &self.training {
            w.str(&t.name);
            w.usize(t.width);
            w.usize(t.height);
        }
        c.push("TRAINING", w.into_bytes());
        let s = &self.shape;
        let mut w = ByteWriter::new();
        w.usize(s.n_points);
        w.u32(u32::from(s.has_depth));
        for i in &s.info {
            w.u32(i.path);
            w.u32(i.point_type.0);
            w.usize(i.connects_from);
            w.usize(i.connects_to);
        }
        let tri: Vec<u32> = s
            .triangulation
            .triangles
            .iter()
            .flat_map(|t| t.iter().map(|&v| v as u32))
            .collect();
        w.u32s(&tri);
        write_pca(&mut w, &s.pca);
        w.f64s(&[s.mean_pose.a, s.mean_pose.b, s.mean_pose.tx, s.mean_pose.ty]);
        w.f64s(&s.extent);
        c.push("SHAPE", w.into_bytes());
        for l in &self.levels {
            let mut w = ByteWriter::new();
            w.usize(l.level);
            w.usize(l.frame.width());
            w.usize(l.frame.height());
            let pts: Vec<f64> = l.frame.shape().iter().flat_map(|p| [p.x, p.y]).collect();
            w.f64s(&pts);
            w.f64s(&[l.frame_offset.x, l.frame_offset.y]);
            write_pca(&mut w, &l.texture);
            w.f32s(&l.mean_texture);
            write_pca(&mut w, &l.combined);
            w.f64(l.weight);
            w.f32s(&l.predictor);
            w.f64(l.training_error);
            w.usize(l.checks.len());
            for ch in &l.checks {
                w.str(&ch.kind);
                w.f64(ch.before);
                w.f64(ch.after);
            }
            c.push(&format!("LEVEL{}", l.level), w.into_bytes());
        }
        let mut w = ByteWriter::new();
        w.usize(self.mirrored);
        c.push("BUILD", w.into_bytes());
        if let Some(b) = &self.boxes {
            let mut w = ByteWriter::new();
            w.usize(b.images);
            w.usize(b.found);
            w.f64s(&b.log_scale);
            w.f64s(&b.offset_x);
            w.f64s(&b.offset_y);
            c.push("BOXES", w.into_bytes());
        }
        if let Some(q) = &self.loss {
            let mut w = ByteWriter::new();
            w.str(&q.split);
            w.usize(q.folds);
            w.usize(q.right);
            w.usize(q.wrong);
            w.f64s(&[
                q.right_median,
                q.right_high,
                q.wrong_low,
                q.threshold,
                q.margin,
                q.false_loss,
                q.wrong_kept,
            ]);
            c.push("LOSS", w.into_bytes());
        }
        c
    }

    /// A model from a container read from `path` (named in errors).
    pub fn from_container(c: &Container, path: &Path) -> Result<Self> {
        let sec = c.require("SETTINGS", path)?;
        let mut r = ByteReader::new(sec, "SETTINGS", path);
        let settings =
            BuildSettings::from_model_toml(&r.str()?, &format!("{} SETTINGS", path.display()))?;
        r.finish()?;

        let sec = c.require("TRAINING", path)?;
        let mut r = ByteReader::new(sec, "TRAINING", path);
        let training = r.list(|r| {
            Ok(TrainingRecord {
                name: r.str()?,
                width: r.usize()?,
                height: r.usize()?,
            })
        })?;
        r.finish()?;

        let sec = c.require("SHAPE", path)?;
        let mut r = ByteReader::new(sec, "SHAPE", path);
        let n_points = r.usize()?;
        if !(3..=1_000_000).contains(&n_points) {
            return Err(r
                .error(format!("point count {n_points} is implausible"))
                .into());
        }
        let has_depth = r.u32()? != 0;
        let mut info = Vec::with_capacity(n_points);
        for _ in 0..n_points {
            let path_id = r.u32()?;
            let t = r.u32()?;
            let from = r.usize()?;
            let to = r.usize()?;
            if from >= n_points || to >= n_points {
                return Err(r.error("point connectivity out of range").into());
            }
            info.push(PointInfo {
                path: path_id,
                point_type: PointType(t),
                connects_from: from,
                connects_to: to,
                user: None,
            });
        }
        let tri = r.u32s()?;
        if tri.len() % 3 != 0 {
            return Err(r
                .error("triangulation length is not a multiple of 3")
                .into());
        }
        let triangulation = Triangulation::new(
            tri.chunks_exact(3)
                .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
                .collect(),
        );
        triangulation.validate(n_points)?;
        let pca = read_pca(&mut r, "shape PCA")?;
        if pca.dim() != 3 * n_points {
            return Err(r
                .error(format!(
                    "shape PCA has dimension {}, expected {}",
                    pca.dim(),
                    3 * n_points
                ))
                .into());
        }
        let mp = r.f64s_len(4, "mean pose")?;
        let extent = r.f64s_len(2, "extent")?;
        r.finish()?;
        let shape = ShapeModel {
            n_points,
            has_depth,
            info,
            triangulation,
            pca,
            mean_pose: Pose {
                a: mp[0],
                b: mp[1],
                tx: mp[2],
                ty: mp[3],
            },
            extent: [extent[0], extent[1]],
        };

        let mut levels = Vec::new();
        for l in 0..settings.levels {
            let tag = format!("LEVEL{l}");
            let sec = c.require(&tag, path)?;
            let mut r = ByteReader::new(sec, &tag, path);
            let level = r.usize()?;
            if level != l {
                return Err(r.error(format!("holds level {level}")).into());
            }
            let fw = r.usize()?;
            let fh = r.usize()?;
            if fw == 0 || fh == 0 || fw > 1 << 15 || fh > 1 << 15 {
                return Err(r
                    .error(format!("frame size {fw}x{fh} is implausible"))
                    .into());
            }
            let pts = r.f64s_len(2 * n_points, "frame points")?;
            let off = r.f64s_len(2, "frame offset")?;
            let fshape = Shape2::from_points(
                pts.chunks_exact(2)
                    .map(|p| Vector2::new(p[0], p[1]))
                    .collect(),
                Coordinates::Pixels,
            );
            let frame = ReferenceFrame::with_size(&fshape, shape.triangulation.clone(), fw, fh)?;
            let texture = read_pca(&mut r, "texture PCA")?;
            let channels = settings.channels.count();
            let ns = frame.num_samples() * channels;
            if texture.dim() != ns {
                return Err(r
                    .error(format!(
                        "texture PCA has dimension {}, the frame {} pixels x {channels} channel(s) = {ns}",
                        texture.dim(),
                        frame.num_samples()
                    ))
                    .into());
            }
            let mean_texture = r.f32s_len(ns, "mean texture")?;
            let combined = read_pca(&mut r, "combined PCA")?;
            if combined.dim() != shape.n_modes() + texture.n_modes() {
                return Err(r
                    .error("combined PCA dimension does not match the shape and texture models")
                    .into());
            }
            let weight = r.f64()?;
            if weight.is_nan() || weight <= 0.0 {
                return Err(r.error("shape weight must be positive").into());
            }
            let predictor = r.f32s_len((combined.n_modes() + 4) * ns, "prediction matrix")?;
            let training_error = r.f64()?;
            let checks = r.list(|r| {
                Ok(PredictionCheck {
                    kind: r.str()?,
                    before: r.f64()?,
                    after: r.f64()?,
                })
            })?;
            r.finish()?;
            let mut lm = LevelModel {
                level,
                frame,
                frame_offset: Vector2::new(off[0], off[1]),
                channels,
                texture,
                mean_texture,
                combined,
                weight,
                predictor,
                training_error,
                checks,
                shape_from_c: Vec::new(),
                shape_offset: Vec::new(),
                texture_from_c: Vec::new(),
                texture_offset: Vec::new(),
                c_sd: Vec::new(),
                c_from_bs: Vec::new(),
                c_offset: Vec::new(),
                po_basis: Vec::new(),
                po_mean: Vec::new(),
            };
            lm.derive(&shape)?;
            levels.push(lm);
        }
        let boxes = match c.section("BOXES") {
            None => None,
            Some(sec) => {
                let mut r = ByteReader::new(sec, "BOXES", path);
                let images = r.usize()?;
                let found = r.usize()?;
                let ls = r.f64s_len(2, "log scale")?;
                let ox = r.f64s_len(2, "x offset")?;
                let oy = r.f64s_len(2, "y offset")?;
                r.finish()?;
                if found > images || ls.iter().chain(&ox).chain(&oy).any(|v| !v.is_finite()) {
                    return Err(r.error("box calibration values are not usable").into());
                }
                Some(BoxCalibration {
                    images,
                    found,
                    log_scale: [ls[0], ls[1]],
                    offset_x: [ox[0], ox[1]],
                    offset_y: [oy[0], oy[1]],
                })
            }
        };
        let loss = match c.section("LOSS") {
            None => None,
            Some(sec) => {
                let mut r = ByteReader::new(sec, "LOSS", path);
                let split = r.str()?;
                let folds = r.usize()?;
                let right = r.usize()?;
                let wrong = r.usize()?;
                let v = r.f64s_len(7, "loss calibration values")?;
                r.finish()?;
                if v[..5].iter().any(|x| !x.is_finite()) || v[4] <= 0.0 {
                    return Err(r.error("loss calibration values are not usable").into());
                }
                Some(LossCalibration {
                    split,
                    folds,
                    right,
                    wrong,
                    right_median: v[0],
                    right_high: v[1],
                    wrong_low: v[2],
                    threshold: v[3],
                    margin: v[4],
                    false_loss: v[5],
                    wrong_kept: v[6],
                })
            }
        };
        let mirrored = match c.section("BUILD") {
            None => 0,
            Some(sec) => {
                let mut r = ByteReader::new(sec, "BUILD", path);
                let n = r.usize()?;
                r.finish()?;
                n
            }
        };
        check_consistency(c, path, &settings, &shape)?;
        Ok(AamModel {
            settings,
            training,
            shape,
            levels,
            boxes,
            loss,
            mirrored,
        })
    }
}

/// What the sections say of each other must agree (an edited file whose checksums were
/// recomputed loaded with contradictions): the sections are the ones this version
/// writes, the settings' level count is the number of level sections, and a built-in
/// scheme named in the settings has the model's point count.
fn check_consistency(
    c: &Container,
    path: &Path,
    settings: &BuildSettings,
    shape: &ShapeModel,
) -> Result<()> {
    let bad = |what: String| crate::amf::AmfError::Malformed {
        path: path.to_path_buf(),
        what,
    };
    for tag in c.tags() {
        let known = matches!(
            tag,
            "SETTINGS" | "TRAINING" | "SHAPE" | "BUILD" | "BOXES" | "LOSS"
        ) || tag
            .strip_prefix("LEVEL")
            .and_then(|l| l.parse::<usize>().ok())
            .is_some_and(|l| l < settings.levels);
        if !known {
            return Err(bad(match tag.strip_prefix("LEVEL") {
                Some(_) => format!(
                    "section '{tag}', but its settings say {} levels",
                    settings.levels
                ),
                None => format!("unknown section '{tag}' (a newer facecap's model?)"),
            })
            .into());
        }
    }
    if let Some(name) = settings.scheme.as_deref()
        && let Ok(scheme) = facecap_core::scheme::Scheme::builtin(name)
        && scheme.points() != shape.n_points
    {
        return Err(bad(format!(
            "its settings name the scheme '{name}' ({} points), but the model has {} points",
            scheme.points(),
            shape.n_points
        ))
        .into());
    }
    Ok(())
}

fn write_pca(w: &mut ByteWriter, p: &Pca) {
    w.f64s(p.mean.as_slice());
    w.usize(p.components.ncols());
    w.f64s(p.components.as_slice());
    w.f64s(p.eigenvalues.as_slice());
    w.f64(p.total_variance);
}

fn read_pca(r: &mut ByteReader, what: &str) -> Result<Pca> {
    let mean = r.f64s()?;
    let m = r.usize()?;
    let d = mean.len();
    let comps = r.f64s()?;
    if d == 0 || comps.len() != d.saturating_mul(m) {
        return Err(r
            .error(format!(
                "{what}: {} component values for dimension {d} and {m} modes",
                comps.len()
            ))
            .into());
    }
    let eig = r.f64s_len(m, &format!("{what} eigenvalues"))?;
    let total = r.f64()?;
    Ok(Pca {
        mean: DVector::from_vec(mean),
        components: DMatrix::from_vec(d, m, comps),
        eigenvalues: DVector::from_vec(eig),
        total_variance: total,
    })
}
