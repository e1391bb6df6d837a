//! The string editor's state (thesis chapter 11's third program), without a GUI: a mesh,
//! a landmark scheme and, per landmark, the vertex its string is tied to. The
//! `puppet-strings` window turns clicks and keys into these calls; tests drive them
//! directly.
//!
//! A click is a ray ([`crate::strings::click_ray_pixels`]); [`StringEditor::pick`] ties
//! the current landmark to the vertex [`pick_vertex`] finds (the nearest corner of the
//! first triangle the ray hits, so never a vertex behind the surface) and moves on to
//! the next landmark without a string. [`StringEditor::mirror`] ties a landmark to the
//! mirror image of its left/right partner's vertex across the mesh's plane of symmetry
//! (x = the mean of the tied partners' midpoints, else the middle of the mesh's extent
//! in x). Every edit can be undone and redone; [`StringEditor::save`] writes the strings
//! file atomically once every landmark has a string.

use std::path::Path;

use facecap_core::scheme::Scheme;
use facecap_mesh::{Bvh, Ray, TriMesh};
use nalgebra::Vector3;

use crate::PuppetError;
use crate::strings::Strings;

/// Groups of vertices at the same point (within 1e-9 of their size): per vertex, its
/// group when it has company.
fn twin_groups(p: &[Vector3<f64>]) -> Vec<Option<std::sync::Arc<Vec<u32>>>> {
    let mut order: Vec<u32> = (0..p.len() as u32).collect();
    order.sort_by(|&a, &b| {
        let (a, b) = (p[a as usize], p[b as usize]);
        a.x.total_cmp(&b.x)
            .then(a.y.total_cmp(&b.y))
            .then(a.z.total_cmp(&b.z))
    });
    let mut out = vec![None; p.len()];
    let mut i = 0;
    while i < order.len() {
        let at = p[order[i] as usize];
        let tol = 1e-9 * (1.0 + at.norm());
        let mut j = i + 1;
        // Sorted by x first: the group's members are within tol in x of the first.
        let mut group = vec![order[i]];
        while j < order.len() && p[order[j] as usize].x - at.x <= tol {
            if (p[order[j] as usize] - at).norm() <= tol {
                group.push(order[j]);
            }
            j += 1;
        }
        if group.len() > 1 {
            let g = std::sync::Arc::new(group.clone());
            for &v in &group {
                if out[v as usize].is_none() {
                    out[v as usize] = Some(g.clone());
                }
            }
        }
        i += 1;
    }
    out
}

/// Whether a part (by its material's or its own name) is one a face's strings are never
/// tied to: eyeballs (sclera, iris, pupil, cornea), eye sockets, teeth, tongue, gums,
/// lashes. Compared without case, as substrings (`M_ScleraLeft`, `pupil`,
/// `M_GumsTongue`; the sample puppet's `socket`, whose inside shows at the eye corners).
pub fn is_unstrung_part(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    [
        "sclera", "iris", "pupil", "cornea", "eyeball", "socket", "teeth", "tooth", "tongue",
        "gum", "lash",
    ]
    .iter()
    .any(|k| n.contains(k))
}

/// One edit: the landmark, its vertex before and after, and the current landmark
/// before.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Edit {
    landmark: usize,
    before: Option<u32>,
    after: Option<u32>,
    current_before: usize,
}

/// The editor: the mesh, the scheme, the strings tied so far, the landmark being placed,
/// the undo history.
#[derive(Debug, Clone)]
pub struct StringEditor {
    mesh: TriMesh,
    /// The triangles a click can hit (the mesh without the parts [`StringEditor::skip_parts`]
    /// leaves out); same vertices.
    pick_mesh: TriMesh,
    /// Its ray-casting hierarchy.
    bvh: Bvh,
    /// Per vertex, the other vertices at the same point (a closed mouth's lips), if any.
    twins: Vec<Option<std::sync::Arc<Vec<u32>>>>,
    scheme: Scheme,
    tied: Vec<Option<u32>>,
    current: usize,
    mirror_of: Option<Vec<usize>>,
    undo: Vec<Edit>,
    redo: Vec<Edit>,
    saved: Vec<Option<u32>>,
}

impl StringEditor {
    /// An editor with no strings yet, placing the scheme's first landmark.
    pub fn new(mesh: TriMesh, scheme: Scheme) -> Self {
        let n = scheme.points();
        let mirror_of = scheme.mirror();
        let bvh = Bvh::build(&mesh);
        let twins = twin_groups(&mesh.positions);
        StringEditor {
            pick_mesh: mesh.clone(),
            bvh,
            twins,
            mesh,
            scheme,
            tied: vec![None; n],
            current: 0,
            mirror_of,
            undo: Vec::new(),
            redo: Vec::new(),
            saved: vec![None; n],
        }
    }

    /// An editor that starts from an existing strings file's vertices (checked against
    /// the mesh and the scheme's point count).
    pub fn with_strings(
        mesh: TriMesh,
        scheme: Scheme,
        strings: &Strings,
    ) -> Result<Self, PuppetError> {
        strings.check_mesh(&mesh)?;
        if strings.len() != scheme.points() {
            return Err(PuppetError::Invalid(format!(
                "the strings have {} landmarks, the scheme '{}' {}",
                strings.len(),
                scheme.name(),
                scheme.points()
            )));
        }
        let mut e = StringEditor::new(mesh, scheme);
        e.tied = strings.vertices.iter().map(|&v| Some(v)).collect();
        e.saved = e.tied.clone();
        e.current = e.next_untied(0).unwrap_or(0);
        Ok(e)
    }

    /// Leaves the parts whose material name (or part name) `skip` accepts out of
    /// picking: a click goes through them to the surface behind. Returns how many
    /// triangles that leaves out.
    pub fn skip_parts(&mut self, skip: impl Fn(&str) -> bool) -> usize {
        let mut m = self.mesh.clone();
        let mut hidden = vec![false; m.triangles.len()];
        for part in &m.parts {
            let name = part
                .material
                .and_then(|i| m.materials.get(i))
                .map_or(part.name.as_str(), |mat| mat.name.as_str());
            if skip(name) || skip(&part.name) {
                for t in part.triangles.clone() {
                    hidden[t] = true;
                }
            }
        }
        let n = m.retain_triangles(|t, _| !hidden[t]);
        self.bvh = Bvh::build(&m);
        self.pick_mesh = m;
        n
    }

    /// [`StringEditor::skip_parts`] with [`is_unstrung_part`]: eyeballs, teeth, tongue,
    /// gums and lashes, which carry no strings and sit in front of the skin's eye and lip
    /// corners.
    pub fn skip_eyes_and_teeth(&mut self) -> usize {
        self.skip_parts(is_unstrung_part)
    }

    /// The mesh.
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// The scheme.
    pub fn scheme(&self) -> &Scheme {
        &self.scheme
    }

    /// Per landmark, its string's vertex.
    pub fn tied(&self) -> &[Option<u32>] {
        &self.tied
    }

    /// The landmark the next pick ties.
    pub fn current(&self) -> usize {
        self.current
    }

    /// The current landmark's name (or its number).
    pub fn current_name(&self) -> String {
        self.name(self.current)
    }

    /// A landmark's name (or `#i` where the scheme names none).
    pub fn name(&self, landmark: usize) -> String {
        self.scheme
            .point_name(landmark)
            .map_or_else(|| format!("#{landmark}"), str::to_string)
    }

    /// How many landmarks have a string.
    pub fn done(&self) -> usize {
        self.tied.iter().filter(|t| t.is_some()).count()
    }

    /// Whether there are edits since the last save (or the strings it started from).
    pub fn is_dirty(&self) -> bool {
        self.tied != self.saved
    }

    /// Makes `landmark` the current one.
    pub fn select(&mut self, landmark: usize) -> Result<(), PuppetError> {
        self.check(landmark)?;
        self.current = landmark;
        Ok(())
    }

    fn check(&self, landmark: usize) -> Result<(), PuppetError> {
        if landmark >= self.tied.len() {
            return Err(PuppetError::Invalid(format!(
                "landmark {landmark} out of range: the scheme '{}' has {}",
                self.scheme.name(),
                self.tied.len()
            )));
        }
        Ok(())
    }

    /// The first landmark from `from` on (wrapping) without a string.
    fn next_untied(&self, from: usize) -> Option<usize> {
        let n = self.tied.len();
        (0..n)
            .map(|k| (from + k) % n)
            .find(|&i| self.tied[i].is_none())
    }

    fn apply(&mut self, landmark: usize, vertex: Option<u32>) {
        let edit = Edit {
            landmark,
            before: self.tied[landmark],
            after: vertex,
            current_before: self.current,
        };
        self.tied[landmark] = vertex;
        self.undo.push(edit);
        self.redo.clear();
        if vertex.is_some() {
            self.current = self.next_untied(landmark + 1).unwrap_or(landmark);
        } else {
            self.current = landmark;
        }
    }

    /// Ties `landmark` to `vertex` (a re-pick of a tied one moves its string).
    pub fn tie(&mut self, landmark: usize, vertex: u32) -> Result<(), PuppetError> {
        self.check(landmark)?;
        if vertex as usize >= self.mesh.positions.len() {
            return Err(PuppetError::Invalid(format!(
                "vertex {vertex} out of range: the mesh has {}",
                self.mesh.positions.len()
            )));
        }
        if let Some(other) = self
            .tied
            .iter()
            .enumerate()
            .position(|(i, t)| i != landmark && *t == Some(vertex))
        {
            return Err(PuppetError::Invalid(format!(
                "vertex {vertex} already holds the string of {}: a vertex takes one string",
                self.name(other)
            )));
        }
        self.apply(landmark, Some(vertex));
        Ok(())
    }

    /// A click: ties the current landmark to the vertex the ray picks. Returns the
    /// vertex, or `None` when the ray misses the mesh (nothing changes).
    ///
    /// Where the mesh has several vertices at the picked point (a closed mouth's upper and
    /// lower lip), the one for this landmark is chosen: for a landmark of the scheme's
    /// upper lip the one whose triangles lie highest, for the lower lip the lowest, else
    /// the first without a string.
    pub fn pick(&mut self, ray: &Ray) -> Result<Option<u32>, PuppetError> {
        let Some(v) = self.candidate(ray) else {
            return Ok(None);
        };
        self.tie(self.current, v)?;
        Ok(Some(v))
    }

    /// The vertex [`StringEditor::pick`] would tie the current landmark to along `ray`,
    /// without tying it.
    pub fn candidate(&self, ray: &Ray) -> Option<u32> {
        let hit = self.bvh.raycast(&self.pick_mesh, ray)?;
        let p = &self.pick_mesh.positions;
        self.pick_mesh.triangles[hit.triangle]
            .iter()
            .copied()
            .min_by(|&a, &b| {
                ray.distance_to_point(&p[a as usize])
                    .total_cmp(&ray.distance_to_point(&p[b as usize]))
            })
            .map(|v| self.among_twins(v))
    }

    /// The first hit of `ray` on the pickable surface (what a click would hit).
    pub fn first_hit(&self, ray: &Ray) -> Option<facecap_mesh::RayHit> {
        self.bvh.raycast(&self.pick_mesh, ray)
    }

    /// The corners of the first triangle `ray` hits (each resolved among coincident
    /// vertices as [`StringEditor::pick`] does): what a window snaps a click to, choosing
    /// the corner shown nearest the cursor over a few rays around it.
    pub fn corners_hit(&self, ray: &Ray) -> Vec<u32> {
        match self.bvh.raycast(&self.pick_mesh, ray) {
            Some(hit) => self.pick_mesh.triangles[hit.triangle]
                .iter()
                .map(|&v| self.among_twins(v))
                .collect(),
            None => Vec::new(),
        }
    }

    /// `v` or the vertex at the same point that suits the current landmark.
    fn among_twins(&self, v: u32) -> u32 {
        let p = &self.mesh.positions;
        let at = p[v as usize];
        let Some(twins) = self.twins.get(v as usize).and_then(|t| t.as_ref()) else {
            return v;
        };
        let twins: Vec<u32> = twins.to_vec();
        let free = |u: &u32| {
            !self
                .tied
                .iter()
                .enumerate()
                .any(|(i, t)| i != self.current && *t == Some(*u))
        };
        let upper = self
            .scheme
            .upper_lip()
            .is_ok_and(|g| g.contains(&self.current));
        let lower = self
            .scheme
            .lower_lip()
            .is_ok_and(|g| g.contains(&self.current));
        let is_corner = self
            .scheme
            .mouth_corners()
            .is_ok_and(|c| c.contains(&self.current));
        if (upper || lower) && !(upper && lower) && !is_corner {
            // The mean height of the triangles around each twin.
            let height = |u: u32| -> f64 {
                let (mut sum, mut n) = (0.0, 0);
                for t in &self.mesh.triangles {
                    if t.contains(&u) {
                        sum += t.iter().map(|&k| p[k as usize].y).sum::<f64>() / 3.0;
                        n += 1;
                    }
                }
                if n == 0 { at.y } else { sum / n as f64 }
            };
            let best = twins.iter().copied().filter(free).max_by(|&a, &b| {
                let (ha, hb) = (height(a), height(b));
                if upper {
                    ha.total_cmp(&hb)
                } else {
                    hb.total_cmp(&ha)
                }
            });
            if let Some(b) = best {
                return b;
            }
        }
        if free(&v) {
            v
        } else {
            twins.into_iter().find(free).unwrap_or(v)
        }
    }

    /// Removes a landmark's string (it becomes the current landmark).
    pub fn clear(&mut self, landmark: usize) -> Result<(), PuppetError> {
        self.check(landmark)?;
        if self.tied[landmark].is_some() {
            self.apply(landmark, None);
        }
        Ok(())
    }

    /// The x of the mesh's plane of symmetry: the mean midpoint of the tied left/right
    /// pairs, else the middle of the mesh's extent in x.
    pub fn symmetry_x(&self) -> f64 {
        let p = &self.mesh.positions;
        let mut sum = 0.0;
        let mut n = 0;
        if let Some(m) = &self.mirror_of {
            for (i, &j) in m.iter().enumerate() {
                if let (true, Some(a), Some(b)) = (i < j, self.tied[i], self.tied[j]) {
                    sum += 0.5 * (p[a as usize].x + p[b as usize].x);
                    n += 1;
                }
            }
        }
        if n > 0 {
            return sum / n as f64;
        }
        let (lo, hi) = p
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                (lo.min(q.x), hi.max(q.x))
            });
        0.5 * (lo + hi)
    }

    /// Ties `landmark` to the vertex nearest the mirror image of its left/right
    /// partner's vertex. Errors when the scheme pairs no landmarks by name, the landmark
    /// is its own partner (a midline point), or the partner has no string.
    pub fn mirror(&mut self, landmark: usize) -> Result<u32, PuppetError> {
        self.check(landmark)?;
        let partner = self
            .mirror_of
            .as_ref()
            .map(|m| m[landmark])
            .ok_or_else(|| {
                PuppetError::Invalid(format!(
                    "the scheme '{}' pairs no left and right landmarks by name",
                    self.scheme.name()
                ))
            })?;
        if partner == landmark {
            return Err(PuppetError::Invalid(format!(
                "{} lies on the midline: it has no mirror partner",
                self.name(landmark)
            )));
        }
        let v = self.tied[partner].ok_or_else(|| {
            PuppetError::Invalid(format!(
                "{} has no string yet to mirror",
                self.name(partner)
            ))
        })?;
        let c = self.symmetry_x();
        let q = self.mesh.positions[v as usize];
        let image = Vector3::new(2.0 * c - q.x, q.y, q.z);
        let nearest = self
            .mesh
            .positions
            .iter()
            .enumerate()
            .min_by(|a, b| {
                (a.1 - image)
                    .norm_squared()
                    .total_cmp(&(b.1 - image).norm_squared())
            })
            .map(|(i, _)| i as u32)
            .ok_or_else(|| PuppetError::Invalid("the mesh has no vertices".into()))?;
        self.tie(landmark, nearest)?;
        Ok(nearest)
    }

    /// Ties every untied landmark whose name a landmark of `other_scheme` has to the
    /// vertex `other` ties that landmark to (e.g. the eye and mouth corners of an
    /// `imm-73` puppet from its `facecap-sparse` strings). Returns how many were tied; a
    /// vertex already holding a string is skipped.
    pub fn tie_by_name(
        &mut self,
        other: &Strings,
        other_scheme: &Scheme,
    ) -> Result<usize, PuppetError> {
        other.check_mesh(&self.mesh)?;
        if other.len() != other_scheme.points() {
            return Err(PuppetError::Invalid(format!(
                "the strings have {} landmarks, their scheme '{}' {}",
                other.len(),
                other_scheme.name(),
                other_scheme.points()
            )));
        }
        let mut n = 0;
        for i in 0..self.tied.len() {
            if self.tied[i].is_some() {
                continue;
            }
            let Some(j) = self
                .scheme
                .point_name(i)
                .and_then(|name| other_scheme.index_of(name))
            else {
                continue;
            };
            let v = other.vertices[j];
            if self.tied.contains(&Some(v)) {
                continue;
            }
            self.apply(i, Some(v));
            n += 1;
        }
        Ok(n)
    }

    /// Places every untied landmark from a template: `template` holds the scheme's
    /// points in a frontal picture of a face (image coordinates, y down; e.g. an AAM's
    /// mean shape). The template is aligned by a similarity on the landmarks tied
    /// already (at least three, not on one line), seen from the front (the puppet faces
    /// +z with +y up); each other landmark is then tied to the vertex a click at its
    /// aligned position would pick, or where that vertex holds a string, to the free
    /// vertex nearest the point hit; a landmark whose line of sight misses the mesh (a
    /// jaw point beyond a face mask's edge) gets the free vertex nearest that line, on the
    /// mesh's outline. Returns how many were placed; each is an edit
    /// ([`StringEditor::undo`] takes it back).
    ///
    /// Errors: a template of another length or with non-finite points, fewer than three
    /// tied landmarks, or a template that does not match them (aligned, the tied points
    /// are on average more than a fifth of their spread away: another scheme, or a mirrored
    /// or turned puppet).
    pub fn place_from_template(
        &mut self,
        template: &[nalgebra::Vector2<f64>],
    ) -> Result<usize, PuppetError> {
        use facecap_core::procrustes::{FitKind, align_points};
        use nalgebra::Vector2;
        if template.len() != self.tied.len() {
            return Err(PuppetError::Invalid(format!(
                "the template has {} points, the scheme '{}' {}",
                template.len(),
                self.scheme.name(),
                self.tied.len()
            )));
        }
        if let Some(i) = template
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(PuppetError::Invalid(format!(
                "template point {i} is not a finite number"
            )));
        }
        let p = &self.mesh.positions;
        let (src, dst): (Vec<Vector2<f64>>, Vec<Vector2<f64>>) = self
            .tied
            .iter()
            .enumerate()
            .filter_map(|(i, t)| {
                t.map(|v| {
                    let q = p[v as usize];
                    (
                        Vector2::new(template[i].x, -template[i].y),
                        Vector2::new(q.x, q.y),
                    )
                })
            })
            .unzip();
        if src.len() < 3 {
            return Err(PuppetError::Invalid(format!(
                "{} landmarks have a string: placing from a template needs at least 3",
                src.len()
            )));
        }
        let fit = align_points(&src, &dst, FitKind::Similarity).map_err(|e| {
            PuppetError::Invalid(format!(
                "cannot align the template on the tied landmarks: {e}"
            ))
        })?;
        let centre = dst.iter().sum::<Vector2<f64>>() / dst.len() as f64;
        let spread = (dst.iter().map(|q| (q - centre).norm_squared()).sum::<f64>()
            / dst.len() as f64)
            .sqrt();
        if fit.rms.is_nan() || fit.rms > 0.2 * spread {
            return Err(PuppetError::Invalid(format!(
                "the template does not match the {} tied landmarks seen from the front: \
                 aligned, they are {:.3} apart on average, {:.0}% of their spread (another \
                 scheme, or a puppet that does not face +z with +y up?)",
                src.len(),
                fit.rms,
                100.0 * fit.rms / spread
            )));
        }
        let z_front = p.iter().map(|q| q.z).fold(f64::NEG_INFINITY, f64::max);
        let extent = facecap_mesh::Aabb::of_points(p).map_or(1.0, |b| b.diagonal().max(1e-9));
        let untied: Vec<usize> = (0..self.tied.len())
            .filter(|&i| self.tied[i].is_none())
            .collect();
        let mut placed = 0;
        for i in untied {
            let at = fit
                .transform
                .apply_point(&Vector2::new(template[i].x, -template[i].y));
            let ray = Ray {
                origin: Vector3::new(at.x, at.y, z_front + extent),
                direction: Vector3::new(0.0, 0.0, -1.0),
            };
            let before = self.current;
            self.current = i;
            let v = match self.first_hit(&ray) {
                Some(hit) => self
                    .candidate(&ray)
                    .filter(|v| !self.tied.contains(&Some(*v)))
                    .or_else(|| self.nearest_free(|q| (q - hit.point).norm_squared())),
                // Beyond the mesh's outline (a jaw point past a face mask's edge): the
                // free vertex nearest the line of sight.
                None => self.nearest_free(|q| ray.distance_to_point(q)),
            };
            self.current = before;
            if let Some(v) = v {
                self.apply(i, Some(v));
                placed += 1;
            }
        }
        Ok(placed)
    }

    /// The pickable vertex without a string with the smallest `distance`.
    fn nearest_free(&self, distance: impl Fn(&Vector3<f64>) -> f64) -> Option<u32> {
        let p = &self.pick_mesh.positions;
        let mut used = vec![false; p.len()];
        for t in &self.pick_mesh.triangles {
            for &v in t {
                used[v as usize] = true;
            }
        }
        for v in self.tied.iter().flatten() {
            used[*v as usize] = false;
        }
        (0..p.len())
            .filter(|&v| used[v])
            .min_by(|&a, &b| distance(&p[a]).total_cmp(&distance(&p[b])))
            .map(|v| v as u32)
    }

    /// Undoes the last edit; false when there is none.
    pub fn undo(&mut self) -> bool {
        let Some(e) = self.undo.pop() else {
            return false;
        };
        self.tied[e.landmark] = e.before;
        self.current = e.current_before;
        self.redo.push(e);
        true
    }

    /// Redoes the last undone edit; false when there is none.
    pub fn redo(&mut self) -> bool {
        let Some(e) = self.redo.pop() else {
            return false;
        };
        self.tied[e.landmark] = e.after;
        self.current = if e.after.is_some() {
            self.next_untied(e.landmark + 1).unwrap_or(e.landmark)
        } else {
            e.landmark
        };
        self.undo.push(e);
        true
    }

    /// The strings, once every landmark has one (else the first without is named).
    pub fn strings(&self) -> Result<Strings, PuppetError> {
        if let Some(i) = self.tied.iter().position(Option::is_none) {
            return Err(PuppetError::Invalid(format!(
                "{} of {} landmarks have a string: {} has none",
                self.done(),
                self.tied.len(),
                self.name(i)
            )));
        }
        let vertices: Vec<u32> = self.tied.iter().flatten().copied().collect();
        let mut s = Strings::from_vertices(self.scheme.name(), vertices);
        s.mesh_vertices = Some(self.mesh.positions.len());
        s.check_mesh(&self.mesh)?;
        Ok(s)
    }

    /// Writes the strings file atomically (see [`Strings::write`]); the editor is then
    /// clean.
    pub fn save(&mut self, path: &Path, mesh_name: Option<&str>) -> Result<(), PuppetError> {
        let mut s = self.strings()?;
        s.mesh = mesh_name.map(str::to_string);
        s.write(path)?;
        self.saved = self.tied.clone();
        Ok(())
    }

    /// The tied strings' positions on the rest mesh, `(landmark, position)`.
    pub fn markers(&self) -> Vec<(usize, Vector3<f64>)> {
        self.tied
            .iter()
            .enumerate()
            .filter_map(|(i, t)| t.map(|v| (i, self.mesh.positions[v as usize])))
            .collect()
    }
}
