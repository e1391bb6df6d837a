//! Landmark schemes: the built-in schemes are consistent, their index assignments match
//! the annotated images in `../shared/data` (when present), and malformed scheme text
//! gives the documented errors.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use facecap_core::scheme::{Scheme, SchemeError};

// ---------------------------------------------------------------------------------------
// Built-in schemes on their own
// ---------------------------------------------------------------------------------------

#[test]
fn every_builtin_parses_and_is_consistent() {
    let names = Scheme::builtin_names();
    for expected in [
        "imm-73",
        "cootes-58",
        "facecap-sparse",
        "ibug-68",
        "facecap-expressive",
    ] {
        assert!(names.contains(&expected), "{expected} is not built in");
    }
    for name in names {
        let s = Scheme::builtin(name).unwrap();
        assert_eq!(s.name(), name);
        assert!(!s.description().is_empty(), "{name}: no description");
        let n = s.points();
        for (g, idx) in s.groups() {
            assert!(!idx.is_empty(), "{name}: group {g} empty");
            assert!(idx.iter().all(|&i| i < n), "{name}: group {g} out of range");
        }
        let names = s
            .names()
            .unwrap_or_else(|| panic!("{name}: no point names"));
        assert_eq!(names.len(), n);

        // Every builtin has eyes, brows, outer lips, lip split, corners.
        s.require_all(&[
            "right_eye",
            "left_eye",
            "right_eyebrow",
            "left_eyebrow",
            "outer_lips",
            "upper_lip",
            "lower_lip",
            "mouth_corners",
            "outer_eye_corners",
        ])
        .unwrap();

        // The normalisation pair is the outer eye corners.
        assert_eq!(s.normalisation(), s.eye_corners_outer().unwrap(), "{name}");
        let [r, l] = s.eye_corners_outer().unwrap();
        assert!(s.group("right_eye").unwrap().contains(&r));
        assert!(s.group("left_eye").unwrap().contains(&l));
        assert_eq!(s.point_name(r), Some("right_eye_outer"), "{name}");
        assert_eq!(s.point_name(l), Some("left_eye_outer"), "{name}");

        // Upper and lower lip share only corners, and together cover the lip loops.
        let upper: BTreeSet<usize> = s.upper_lip().unwrap().iter().copied().collect();
        let lower: BTreeSet<usize> = s.lower_lip().unwrap().iter().copied().collect();
        let mut corners: BTreeSet<usize> = s.mouth_corners().unwrap().into_iter().collect();
        if let Ok(inner) = s.inner_mouth_corners() {
            corners.extend(inner);
        }
        assert!(upper.intersection(&lower).all(|p| corners.contains(p)));
        let mouth: BTreeSet<usize> = upper.union(&lower).copied().collect();
        let mut loops: BTreeSet<usize> = s.mouth_polygon().unwrap().iter().copied().collect();
        if let Ok(inner) = s.inner_mouth_polygon() {
            loops.extend(inner.iter().copied());
        }
        assert_eq!(
            mouth, loops,
            "{name}: lip split does not cover the lip loops"
        );
        let [mr, ml] = s.mouth_corners().unwrap();
        assert_eq!(s.point_name(mr), Some("mouth_right_corner"), "{name}");
        assert_eq!(s.point_name(ml), Some("mouth_left_corner"), "{name}");

        // Distinct features do not share points.
        let features = [
            "right_eye",
            "left_eye",
            "right_eyebrow",
            "left_eyebrow",
            "nose",
            "outer_lips",
            "inner_lips",
            "jaw",
        ];
        let mut seen = BTreeSet::new();
        for g in features {
            for &i in s.group(g).unwrap_or(&[]) {
                assert!(seen.insert(i), "{name}: point {i} in two features");
            }
        }

        // Names say which side and feature a point is on.
        for (g, prefix) in [
            ("right_eye", "right_eye_"),
            ("left_eye", "left_eye_"),
            ("right_eyebrow", "right_brow_"),
            ("left_eyebrow", "left_brow_"),
        ] {
            for &i in s.group(g).unwrap() {
                let pn = s.point_name(i).unwrap();
                assert!(pn.starts_with(prefix), "{name}: {g} has point {i} '{pn}'");
            }
        }
        for &i in s.upper_lip().unwrap() {
            let pn = s.point_name(i).unwrap();
            assert!(
                pn.starts_with("upper_lip") || pn.contains("corner"),
                "{name}: {pn}"
            );
        }
        for &i in s.lower_lip().unwrap() {
            let pn = s.point_name(i).unwrap();
            assert!(
                pn.starts_with("lower_lip") || pn.contains("corner"),
                "{name}: {pn}"
            );
        }

        // The file text is available and round-trips.
        let text = Scheme::builtin_text(name).unwrap();
        assert!(text.starts_with("# facecap landmark scheme"));
        assert_eq!(
            Scheme::from_toml_str(text, "again")
                .unwrap()
                .groups()
                .count(),
            s.groups().count()
        );
    }
}

#[test]
fn expressive_scheme_is_the_sparse_scheme_plus_nose_cheeks_and_jaw() {
    let sparse = Scheme::builtin("facecap-sparse").unwrap();
    let s = Scheme::builtin("facecap-expressive").unwrap();
    assert_eq!(s.points(), 44);
    let n = sparse.points();
    // The first 36 points are facecap-sparse's, name for name, so that a facecap-sparse
    // shape or strings file carries over by appending.
    assert_eq!(s.names().unwrap()[..n], sparse.names().unwrap()[..]);
    for (g, idx) in sparse.groups() {
        assert_eq!(s.group(g), Some(idx), "group {g}");
    }
    assert_eq!(s.normalisation(), sparse.normalisation());
    let added: Vec<&str> = (n..s.points()).map(|i| s.point_name(i).unwrap()).collect();
    assert_eq!(
        added,
        [
            "nose_tip",
            "right_nostril",
            "left_nostril",
            "right_cheek",
            "left_cheek",
            "right_jaw",
            "chin",
            "left_jaw"
        ]
    );
    assert_eq!(s.group("jaw").unwrap(), [41, 42, 43]);
    assert_eq!(s.group("nose_tip").unwrap(), [36]);
    let m = s.mirror().unwrap();
    assert_eq!((m[37], m[39], m[41], m[42]), (38, 40, 43, 42));
}

#[test]
fn sparse_scheme_layout() {
    let s = Scheme::builtin("facecap-sparse").unwrap();
    assert!((34..=40).contains(&s.points()));
    assert_eq!(s.group("right_eyebrow").unwrap().len(), 5);
    assert_eq!(s.group("left_eyebrow").unwrap().len(), 5);
    // the mouth can open: upper and lower inner lips are separate points
    let inner = s.inner_mouth_polygon().unwrap();
    let upper = s.upper_lip().unwrap();
    let lower = s.lower_lip().unwrap();
    assert!(inner.iter().any(|i| upper.contains(i)));
    assert!(inner.iter().any(|i| lower.contains(i)));
    assert!(inner.iter().all(|i| upper.contains(i) != lower.contains(i)));
}

#[test]
fn ibug_layout() {
    let s = Scheme::builtin("ibug-68").unwrap();
    let range = |a: usize, b: usize| (a..=b).collect::<Vec<_>>();
    assert_eq!(s.group("jaw").unwrap(), range(0, 16));
    assert_eq!(s.group("right_eyebrow").unwrap(), range(17, 21));
    assert_eq!(s.group("left_eyebrow").unwrap(), range(22, 26));
    assert_eq!(s.group("nose").unwrap(), range(27, 35));
    assert_eq!(s.group("right_eye").unwrap(), range(36, 41));
    assert_eq!(s.group("left_eye").unwrap(), range(42, 47));
    assert_eq!(s.mouth_polygon().unwrap(), range(48, 59));
    assert_eq!(s.inner_mouth_polygon().unwrap(), range(60, 67));
    assert_eq!(s.normalisation(), [36, 45]);
    assert_eq!(s.mouth_corners().unwrap(), [48, 54]);
}

#[test]
fn scheme_files_read_from_disk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("imm.toml");
    std::fs::write(&path, Scheme::builtin_text("imm-73").unwrap()).unwrap();
    let s = Scheme::from_file(&path).unwrap();
    assert_eq!(s.origin(), path.display().to_string());
    assert_eq!(
        s.group("jaw"),
        Scheme::builtin("imm-73").unwrap().group("jaw")
    );
    let via = Scheme::builtin_or_file(path.to_str().unwrap()).unwrap();
    assert_eq!(via.points(), 73);
    assert_eq!(Scheme::builtin_or_file("cootes-58").unwrap().points(), 58);

    let missing = dir.path().join("missing.toml");
    let e = Scheme::from_file(&missing).unwrap_err();
    assert!(matches!(e, SchemeError::Io(_)));
    assert!(e.to_string().contains("missing.toml"), "{e}");
}

// ---------------------------------------------------------------------------------------
// Malformed schemes
// ---------------------------------------------------------------------------------------

const GOOD: &str = r#"
name = "tiny"
points = 8
normalisation = [0, 3]
[groups]
right_eye = [0, 1, 2]
left_eye = [3, 4, 5]
outer_eye_corners = [0, 3]
"#;

fn err(text: &str) -> String {
    match Scheme::from_toml_str(text, "test.toml") {
        Ok(s) => panic!("accepted: {s:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn good_tiny_scheme() {
    let s = Scheme::from_toml_str(GOOD, "test.toml").unwrap();
    assert_eq!(s.points(), 8);
    assert!(s.names().is_none());
    assert!(s.point_name(0).is_none());
}

#[test]
fn malformed_schemes_name_the_field() {
    let with_groups = |extra: &str| format!("{GOOD}{extra}\n");
    let normalisation =
        |n: &str| GOOD.replace("normalisation = [0, 3]", &format!("normalisation = {n}"));
    let points = |header: &str| GOOD.replace("points = 8", header);
    let cases: Vec<(String, &str)> = vec![
        (
            with_groups("jaw = [6, 80]"),
            "test.toml: group 'jaw': index 80 out of range for 8 points",
        ),
        (
            with_groups("jaw = [-1]"),
            "test.toml: group 'jaw': index -1 out of range for 8 points",
        ),
        (
            with_groups("jaw = []"),
            "test.toml: group 'jaw': must not be empty",
        ),
        (
            with_groups("jaw = [6, 7, 6]"),
            "test.toml: group 'jaw': index 6 is listed twice",
        ),
        (
            with_groups("Jaw = [6]"),
            "test.toml: group 'Jaw': group names are made of a-z, 0-9 and '_'",
        ),
        (
            with_groups("mouth_corners = [6]"),
            "test.toml: group 'mouth_corners': must list exactly 2 points, found 1",
        ),
        (
            with_groups("outer_lips = [6, 7]"),
            "test.toml: group 'outer_lips': an outline needs at least 3 points, found 2",
        ),
        (
            with_groups("outer_lips = [5, 6, 7]\nmouth_corners = [6, 1]"),
            "test.toml: group 'mouth_corners': point 1 is not on 'outer_lips'",
        ),
        (
            GOOD.replace("outer_eye_corners = [0, 3]", "outer_eye_corners = [1, 2]"),
            "test.toml: group 'outer_eye_corners': point 2 is not on 'left_eye'",
        ),
        (
            with_groups("upper_lip = [5, 6]\nlower_lip = [6, 7]"),
            "test.toml: group 'lower_lip': point 6 is also in 'upper_lip' but is not a mouth corner",
        ),
        (
            normalisation("[3, 3]"),
            "test.toml: normalisation: the two points must be distinct, both are 3",
        ),
        (
            normalisation("[0, 1, 2]"),
            "test.toml: normalisation: must list exactly 2 points, found 3",
        ),
        (
            normalisation("[0, 8]"),
            "test.toml: normalisation: index 8 out of range for 8 points",
        ),
        (
            points("points = 0"),
            "test.toml: points: must be at least 1, found 0",
        ),
        (
            GOOD.replace("name = \"tiny\"", "name = \" \""),
            "test.toml: name: must not be empty",
        ),
        (
            points("points = 4\nnames = [\"a\", \"b\", \"c\"]"),
            "test.toml: names: has 3 names for 4 points",
        ),
        (
            points("points = 4\nnames = [\"a\", \"b\", \"c\", \"a\"]"),
            "test.toml: names[3]: 'a' is already the name of point 0",
        ),
        (
            points("points = 4\nnames = [\"a\", \"\", \"c\", \"d\"]"),
            "test.toml: names[1]: must not be empty",
        ),
    ];
    for (text, expected) in cases {
        let e = err(&text);
        assert!(
            e.starts_with(expected),
            "got\n  {e}\nexpected\n  {expected}\nfor\n{text}"
        );
    }
}

#[test]
fn toml_errors_are_parse_errors() {
    for (text, needle) in [
        ("name = \"x\"\npoints = 3\n", "normalisation"),
        (
            "name = \"x\"\npoints = 3\nnormalisation = [0, 1]\npointz = 3\n",
            "pointz",
        ),
        (
            "name = \"x\"\npoints = \"three\"\nnormalisation = [0, 1]\n",
            "points",
        ),
        ("name = \"x\"\npoints = 3\nnormalisation = [0, 1\n", ""),
        (
            "name = \"x\"\npoints = 3\nnormalisation = [0, 1]\n[groups]\njaw = \"all\"\n",
            "jaw",
        ),
    ] {
        let e = Scheme::from_toml_str(text, "bad.toml").unwrap_err();
        assert!(matches!(e, SchemeError::Parse { .. }), "{e:?}");
        let s = e.to_string();
        assert!(s.starts_with("bad.toml: not a valid scheme file: "), "{s}");
        assert!(s.contains(needle), "{s} should mention {needle}");
    }
}

// ---------------------------------------------------------------------------------------
// Index assignments against the annotated images
// ---------------------------------------------------------------------------------------

/// `assert!` that returns the message as an error instead of panicking.
macro_rules! ensure {
    ($cond:expr $(,)?) => {
        let ok: bool = $cond;
        if !ok {
            return Err(format!("check failed: {}", stringify!($cond)));
        }
    };
    ($cond:expr, $($fmt:tt)+) => {
        let ok: bool = $cond;
        if !ok {
            return Err(format!($($fmt)+));
        }
    };
}

/// `assert_eq!` that returns the message as an error instead of panicking.
macro_rules! ensure_eq {
    ($a:expr, $b:expr, $($fmt:tt)+) => {
        if $a != $b {
            return Err(format!("{} (data gives {:?}, scheme says {:?})", format!($($fmt)+), $a, $b));
        }
    };
}

/// A minimal AAM-API `.asf` reader: the points, in order, as (x, y) in the file's units.
fn read_asf_points(path: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'));
    let n: usize = lines.next().unwrap().parse().unwrap();
    let pts: Vec<(f64, f64)> = lines
        .take(n)
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f[2].parse().unwrap(), f[3].parse().unwrap())
        })
        .collect();
    assert_eq!(pts.len(), n, "{}", path.display());
    pts
}

fn data_dir(name: &str) -> Option<PathBuf> {
    facecap_core::shared::shared_path(name)
}

fn asf_files(dir: &Path) -> Vec<PathBuf> {
    facecap_core::fsutil::files_with_extension(dir, "asf").unwrap()
}

struct Pts<'a> {
    p: &'a [(f64, f64)],
    s: &'a Scheme,
}

impl Pts<'_> {
    fn g(&self, name: &str) -> Vec<(f64, f64)> {
        self.s
            .group(name)
            .unwrap()
            .iter()
            .map(|&i| self.p[i])
            .collect()
    }
    fn mean(&self, name: &str) -> (f64, f64) {
        let g = self.g(name);
        let n = g.len() as f64;
        (
            g.iter().map(|p| p.0).sum::<f64>() / n,
            g.iter().map(|p| p.1).sum::<f64>() / n,
        )
    }
    fn min_y(&self, name: &str) -> f64 {
        self.g(name)
            .iter()
            .map(|p| p.1)
            .fold(f64::INFINITY, f64::min)
    }
    fn max_y(&self, name: &str) -> f64 {
        self.g(name)
            .iter()
            .map(|p| p.1)
            .fold(f64::NEG_INFINITY, f64::max)
    }
    /// The index (in the scheme) of the group's point with the smallest / largest x.
    fn extreme_x(&self, name: &str, largest: bool) -> usize {
        let g = self.s.group(name).unwrap();
        let mut best = g[0];
        for &i in g {
            if (self.p[i].0 > self.p[best].0) == largest && self.p[i].0 != self.p[best].0 {
                best = i;
            }
        }
        best
    }
}

fn segments_cross(a: (f64, f64), b: (f64, f64), c: (f64, f64), d: (f64, f64)) -> bool {
    let orient = |p: (f64, f64), q: (f64, f64), r: (f64, f64)| {
        (q.0 - p.0) * (r.1 - p.1) - (q.1 - p.1) * (r.0 - p.0)
    };
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// The loop has no two non-adjacent edges crossing: the points are in outline order.
fn is_simple_loop(pts: &[(f64, f64)]) -> bool {
    let n = pts.len();
    for i in 0..n {
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            if segments_cross(pts[i], pts[(i + 1) % n], pts[j], pts[(j + 1) % n]) {
                return false;
            }
        }
    }
    true
}

/// Checks one annotated face against the scheme; the error says what is wrong.
fn check_face(s: &Scheme, p: &[(f64, f64)], file: &Path) -> Result<(), String> {
    let f = file.display();
    ensure_eq!(p.len(), s.points(), "{f}");
    let q = Pts { p, s };

    // Subject's right is on the image's left.
    let (re, le) = (q.mean("right_eye"), q.mean("left_eye"));
    ensure!(re.0 < le.0, "{f}: right eye not on the image left");
    let (rb, lb) = (q.mean("right_eyebrow"), q.mean("left_eyebrow"));
    ensure!(rb.0 < lb.0, "{f}: right brow not on the image left");
    // Brows above eyes, on their side.
    ensure!(rb.1 < re.1 && lb.1 < le.1, "{f}: brows not above eyes");
    ensure!(
        (rb.0 - re.0).abs() < (rb.0 - le.0).abs(),
        "{f}: right brow not over right eye"
    );
    ensure!(
        (lb.0 - le.0).abs() < (lb.0 - re.0).abs(),
        "{f}: left brow not over left eye"
    );
    // Eyes above the nose tip-ish, above the mouth.
    let eyes_low = q.max_y("right_eye").max(q.max_y("left_eye"));
    let mouth = q.mean("outer_lips");
    ensure!(
        eyes_low < q.min_y("outer_lips"),
        "{f}: eyes not above the mouth"
    );
    let nose = q.mean("nose");
    ensure!(
        eyes_low < nose.1 && nose.1 < q.min_y("outer_lips"),
        "{f}: nose not between"
    );
    ensure!(
        re.0 < nose.0 && nose.0 < le.0,
        "{f}: nose not between the eyes"
    );
    if s.group("nose_tip").is_some() {
        let tip = q.mean("nose_tip");
        ensure!(eyes_low < tip.1 && tip.1 < mouth.1, "{f}: nose tip");
    }
    // Jaw: the chin is below the mouth, the jaw runs from image left to right and is wider
    // than the eyes.
    let jaw = q.g("jaw");
    ensure!(
        q.max_y("jaw") > q.max_y("outer_lips"),
        "{f}: jaw not below the mouth"
    );
    let (first, last) = (jaw[0], jaw[jaw.len() - 1]);
    ensure!(first.0 < re.0 && last.0 > le.0, "{f}: jaw ends");
    // Brow curves (when open) run image left to right too.
    for b in ["right_eyebrow", "left_eyebrow"] {
        let g = q.g(b);
        if g.len() == 5 {
            ensure!(
                g.windows(2).all(|w| w[0].0 <= w[1].0) && g[0].0 < g[4].0,
                "{f}: {b} order"
            );
        }
    }

    // Corners: extreme x of their outlines, right one on the image left.
    let [mr, ml] = s.mouth_corners().unwrap();
    let mut corners = vec![
        ("outer_lips", false, mr, "right mouth corner"),
        ("outer_lips", true, ml, "left mouth corner"),
    ];
    if let Ok([er, el]) = s.eye_corners_outer() {
        corners.push(("right_eye", false, er, "right outer eye corner"));
        corners.push(("left_eye", true, el, "left outer eye corner"));
    }
    for (outline, leftmost, corner, what) in corners {
        ensure_eq!(q.extreme_x(outline, leftmost), corner, "{f}: {what}");
    }
    ensure!(
        s.normalisation_distance(&shape_of(p)).is_ok(),
        "{f}: normalisation"
    );

    // Outlines are in order.
    for g in ["right_eye", "left_eye", "outer_lips"] {
        ensure!(is_simple_loop(&q.g(g)), "{f}: {g} is not in outline order");
    }

    // Upper lip above lower lip: the upper-only points are above the lower-only ones.
    let corners: Vec<usize> = s.mouth_corners().unwrap().to_vec();
    let only = |mine: &[usize], other: &[usize]| -> Vec<(f64, f64)> {
        mine.iter()
            .filter(|i| !other.contains(i) && !corners.contains(i))
            .map(|&i| p[i])
            .collect()
    };
    let (up, low) = (s.upper_lip().unwrap(), s.lower_lip().unwrap());
    let up_y = only(up, low).iter().map(|p| p.1).sum::<f64>() / only(up, low).len() as f64;
    let low_y = only(low, up).iter().map(|p| p.1).sum::<f64>() / only(low, up).len() as f64;
    ensure!(up_y < low_y, "{f}: upper lip not above lower lip");
    // Each outer upper-lip point is above the outer lower-lip point nearest to it in x.
    let outer = s.mouth_polygon().unwrap();
    for &u in up
        .iter()
        .filter(|i| outer.contains(i) && !corners.contains(i))
    {
        let below = low
            .iter()
            .filter(|i| outer.contains(i) && !corners.contains(i))
            .min_by(|&&a, &&b| (p[a].0 - p[u].0).abs().total_cmp(&(p[b].0 - p[u].0).abs()))
            .unwrap();
        ensure!(
            p[u].1 < p[*below].1,
            "{f}: upper lip point {u} not above {below}"
        );
    }
    // Inner upper lip is not below inner lower lip (closed mouths have them coincide).
    if let Ok(inner) = s.inner_mouth_polygon() {
        let iu: Vec<usize> = inner.iter().copied().filter(|i| up.contains(i)).collect();
        let il: Vec<usize> = inner.iter().copied().filter(|i| low.contains(i)).collect();
        let mean_y = |v: &[usize]| v.iter().map(|&i| p[i].1).sum::<f64>() / v.len() as f64;
        ensure!(mean_y(&iu) <= mean_y(&il) + 1e-9, "{f}: inner lips swapped");
        // and inside the outer lips vertically
        ensure!(mean_y(&iu) > q.min_y("outer_lips") && mean_y(&il) < q.max_y("outer_lips"));
    }
    // Pupils, where the set has them, lie within their eye's horizontal extent.
    for (pupil, eye) in [("right_pupil", "right_eye"), ("left_pupil", "left_eye")] {
        if let Some(&[i]) = s.group(pupil) {
            let lo = p[q.extreme_x(eye, false)].0;
            let hi = p[q.extreme_x(eye, true)].0;
            ensure!(lo < p[i].0 && p[i].0 < hi, "{f}: {pupil} outside {eye}");
        }
    }
    Ok(())
}

fn shape_of(p: &[(f64, f64)]) -> facecap_core::Shape2 {
    facecap_core::Shape2::from_points(
        p.iter()
            .map(|&(x, y)| nalgebra::Vector2::new(x, y))
            .collect(),
        facecap_core::Coordinates::Relative,
    )
}

fn check_set(folder: &str, scheme: &str, expected_files: usize) {
    let Some(dir) = data_dir(folder) else {
        return;
    };
    let s = Scheme::builtin(scheme).unwrap();
    let files = asf_files(&dir);
    assert!(
        files.len() >= expected_files,
        "{}: only {} files",
        dir.display(),
        files.len()
    );
    for file in &files {
        if let Err(e) = check_face(&s, &read_asf_points(file), file) {
            panic!("{e}");
        }
    }
}

#[test]
fn imm_73_matches_the_imm_annotations() {
    check_set("imm-frontal", "imm-73", 100);
}

#[test]
fn cootes_58_matches_the_cootes_annotations() {
    check_set("icaam-cootes", "cootes-58", 21);
}

/// The geometric checks do catch wrong assignments: swapping sides, or the lips, fails.
#[test]
fn geometric_checks_catch_swapped_groups() {
    let Some(dir) = data_dir("imm-frontal") else {
        return;
    };
    let file = dir.join("01_01.asf");
    let pts = read_asf_points(&file);
    let text = Scheme::builtin_text("imm-73").unwrap();
    let swaps = [
        ("right_eye =", "left_eye ="),
        ("right_eyebrow =", "right_eye ="),
        ("upper_lip =", "lower_lip ="),
        ("mouth_corners = [46, 52]", "mouth_corners = [52, 46]"),
    ];
    for (a, b) in swaps {
        let swapped = text
            .replace(a, "@@")
            .replace(b, a)
            .replace("@@", b)
            .replace("outer_eye_corners = [16, 24]\n", "")
            .replace("normalisation = [16, 24]", "normalisation = [0, 1]");
        let s = Scheme::from_toml_str(&swapped, "swapped").unwrap();
        match check_face(&s, &pts, &file) {
            Ok(()) => panic!("swapping '{a}' and '{b}' was not caught"),
            Err(e) => eprintln!("swapping '{a}' and '{b}': {e}"),
        }
    }
}

#[test]
fn builtin_schemes_mirror_by_name_into_their_own_symmetry() {
    for name in [
        "imm-73",
        "cootes-58",
        "facecap-sparse",
        "ibug-68",
        "facecap-expressive",
    ] {
        let s = Scheme::builtin(name).unwrap();
        let m = s
            .mirror()
            .unwrap_or_else(|| panic!("{name}: no mirror by names"));
        assert_eq!(m.len(), s.points(), "{name}");
        for (i, &j) in m.iter().enumerate() {
            assert_eq!(m[j], i, "{name}: {i} -> {j} is not an involution");
        }
        // The normalisation points (outer eye corners) swap.
        let [a, b] = s.normalisation();
        assert_eq!(m[a], b, "{name}");
        // Mouth corners swap.
        let [r, l] = s.mouth_corners().unwrap();
        assert_eq!(m[r], l, "{name}");
    }
    // A scheme whose swapped names are missing has no mirror.
    let t =
        "name = \"lop\"\npoints = 2\nnormalisation = [0, 1]\nnames = [\"left_eye\", \"nose\"]\n";
    assert!(Scheme::from_toml_str(t, "x").unwrap().mirror().is_none());
}
