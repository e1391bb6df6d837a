//! Closed-form tests of Procrustes alignment, generalised Procrustes analysis and PCA.

use facecap_core::pca::{CovarianceNorm, Pca, PcaError, PcaMethod, PcaOptions, Truncation};
use facecap_core::procrustes::{
    Alignment, FitKind, GpaOptions, ProcrustesError, Similarity, align, align_points, align_with,
    centroid_size, generalized_procrustes, procrustes_distance,
};
use facecap_core::rng::Rng;
use facecap_core::shape::{Coordinates, Shape, Shape2, Shape3};
use nalgebra::{
    DMatrix, DVector, Matrix2, Matrix3, Quaternion, SMatrix, SVector, UnitQuaternion, Vector2,
    Vector3,
};

/// An integer in `lo..=hi`.
fn rng_count(rng: &mut Rng, lo: usize, hi: usize) -> usize {
    lo + rng.below((hi - lo + 1) as u64) as usize
}

fn random_shape<const D: usize>(rng: &mut Rng, n: usize, spread: f64) -> Shape<D> {
    let pts = (0..n)
        .map(|_| SVector::<f64, D>::from_fn(|_, _| rng.normal() * spread))
        .collect();
    Shape::from_points(pts, Coordinates::Pixels)
}

fn random_rotation3(rng: &mut Rng) -> Matrix3<f64> {
    let q = Quaternion::new(rng.normal(), rng.normal(), rng.normal(), rng.normal());
    *UnitQuaternion::from_quaternion(q)
        .to_rotation_matrix()
        .matrix()
}

fn random_similarity2(rng: &mut Rng) -> Similarity<2> {
    Similarity::from_angle(
        rng.range(0.5, 2.0),
        rng.range(-std::f64::consts::PI, std::f64::consts::PI),
        Vector2::new(rng.normal() * 50.0, rng.normal() * 50.0),
    )
}

fn random_similarity3(rng: &mut Rng) -> Similarity<3> {
    Similarity::new(
        rng.range(0.5, 2.0),
        random_rotation3(rng),
        Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 50.0,
    )
}

fn max_point_distance<const D: usize>(a: &Shape<D>, b: &Shape<D>) -> f64 {
    a.points
        .iter()
        .zip(&b.points)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max)
}

fn assert_same_transform<const D: usize>(a: &Similarity<D>, b: &Similarity<D>, tol: f64) {
    assert!(
        (a.scale - b.scale).abs() <= tol,
        "scale {} vs {}",
        a.scale,
        b.scale
    );
    assert!(
        (a.rotation - b.rotation).abs().max() <= tol,
        "rotation {} vs {}",
        a.rotation,
        b.rotation
    );
    assert!(
        (a.translation - b.translation).abs().max() <= tol,
        "translation {} vs {}",
        a.translation,
        b.translation
    );
}

// ---------------------------------------------------------------- Procrustes: two shapes

/// Fifty random shapes, each aligned onto a random similarity of itself: the fit finds the
/// similarity exactly; `more` checks each (source, target, truth, fit) further.
fn recovers_random_similarities<const D: usize>(
    seed: u64,
    random_similarity: fn(&mut Rng) -> Similarity<D>,
    more: impl Fn(&Shape<D>, &Shape<D>, &Similarity<D>, &Alignment<D>),
) {
    let mut rng = Rng::new(seed);
    for _ in 0..50 {
        let n = rng_count(&mut rng, 20, 73);
        let source: Shape<D> = random_shape(&mut rng, n, 10.0);
        let truth = random_similarity(&mut rng);
        let target = truth.apply(&source);
        let a = align_with(&source, &target, FitKind::Similarity).unwrap();
        assert_same_transform(&a.transform, &truth, 1e-9);
        assert!(a.rms < 1e-9, "rms {}", a.rms);
        more(&source, &target, &truth, &a);
    }
}

#[test]
fn recovers_random_similarity_2d() {
    recovers_random_similarities(1, random_similarity2, |source, target, truth, a| {
        assert!(a.procrustes_distance < 1e-9);
        assert!((a.transform.angle() - truth.angle()).abs() < 1e-9);
        assert_same_transform(&align(source, target).unwrap(), truth, 1e-9);
    });
}

#[test]
fn recovers_random_similarity_3d() {
    recovers_random_similarities(2, random_similarity3, |source, target, _, a| {
        assert!(max_point_distance(&a.transform.apply(source), target) < 1e-9);
    });
}

#[test]
fn recovers_similarity_of_flat_3d_shape() {
    // A planar point set is enough to determine a 3D rotation (rank 2 = D - 1).
    let mut rng = Rng::new(3);
    let pts = (0..30)
        .map(|_| Vector3::new(rng.normal(), rng.normal(), 0.0))
        .collect();
    let source = Shape3::from_points(pts, Coordinates::Pixels);
    let truth = random_similarity3(&mut rng);
    let target = truth.apply(&source);
    assert_same_transform(&align(&source, &target).unwrap(), &truth, 1e-9);
}

#[test]
fn rigid_fit_keeps_unit_scale_and_finds_rotation() {
    let mut rng = Rng::new(4);
    let source: Shape3 = random_shape(&mut rng, 40, 5.0);
    let rigid = Similarity::new(
        1.0,
        random_rotation3(&mut rng),
        Vector3::new(1.0, -2.0, 3.0),
    );
    let target = rigid.apply(&source);
    let a = align_with(&source, &target, FitKind::Rigid).unwrap();
    assert_same_transform(&a.transform, &rigid, 1e-9);
    assert!(a.sum_squared_error < 1e-18);

    // A scaled target: the rigid fit keeps s = 1 and still finds the rotation; the
    // translation maps the centroid onto the centroid.
    let scaled = Similarity::new(2.0, rigid.rotation, rigid.translation).apply(&source);
    let a = align_with(&source, &scaled, FitKind::Rigid).unwrap();
    assert_eq!(a.transform.scale, 1.0);
    assert!((a.transform.rotation - rigid.rotation).abs().max() < 1e-9);
    let mapped = a.transform.apply(&source);
    assert!((mapped.centroid().unwrap() - scaled.centroid().unwrap()).norm() < 1e-9);
    // The residual is exactly that of the size mismatch: Σ|s x_c - x_c|² = (s-1)² |X|².
    let expected = centroid_size(&source).powi(2);
    assert!((a.sum_squared_error - expected).abs() < 1e-9 * expected);
}

#[test]
fn translation_scale_and_translation_fits() {
    let mut rng = Rng::new(5);
    let source: Shape2 = random_shape(&mut rng, 25, 3.0);
    let truth = Similarity::new(2.5, Matrix2::identity(), Vector2::new(4.0, -7.0));
    let target = truth.apply(&source);
    let a = align_with(&source, &target, FitKind::TranslationScale).unwrap();
    assert_same_transform(&a.transform, &truth, 1e-9);
    let shift = Similarity::from_translation(Vector2::new(-3.0, 0.5));
    let a = align_with(&source, &shift.apply(&source), FitKind::Translation).unwrap();
    assert_same_transform(&a.transform, &shift, 1e-12);
    // A negative least-squares scale (point reflection) is an error, not a reflection.
    let flipped = Similarity::new(-1.0, Matrix2::identity(), Vector2::zeros()).apply(&source);
    assert!(matches!(
        align_with(&source, &flipped, FitKind::TranslationScale),
        Err(ProcrustesError::NonPositiveScale(_))
    ));
}

/// Aligns `source` onto `target` with coordinate `axis` mirrored, by the similarity and the
/// rigid fit: each is still a proper rotation and leaves a residual. Returns the mirrored
/// target and the two fits.
fn proper_fits_onto_mirror<const D: usize>(
    source: &Shape<D>,
    target: &Shape<D>,
    axis: usize,
) -> (Shape<D>, [Alignment<D>; 2]) {
    let mut mirrored = target.clone();
    for p in &mut mirrored.points {
        p[axis] = -p[axis];
    }
    let fits = [FitKind::Similarity, FitKind::Rigid].map(|fit| {
        let a = align_with(source, &mirrored, fit).unwrap();
        let r = DMatrix::from_column_slice(D, D, a.transform.rotation.as_slice());
        assert!(
            (r.determinant() - 1.0).abs() < 1e-12,
            "det {}",
            r.determinant()
        );
        assert!((r.transpose() * &r - DMatrix::identity(D, D)).abs().max() < 1e-12);
        assert!(a.sum_squared_error > 1e-3);
        a
    });
    (mirrored, fits)
}

#[test]
fn mirrored_target_gives_proper_rotation() {
    let mut rng = Rng::new(6);
    // 2D: mirror x.
    let source: Shape2 = random_shape(&mut rng, 30, 4.0);
    proper_fits_onto_mirror(&source, &source, 0);
    // 3D: mirror z; the best reflection would fit exactly, a rotation cannot.
    let source: Shape3 = random_shape(&mut rng, 30, 4.0);
    let truth = random_similarity3(&mut rng);
    let (mirrored, fits) = proper_fits_onto_mirror(&source, &truth.apply(&source), 2);
    for a in fits {
        let r = a.transform.rotation;
        // And it is the best rotation: no small perturbation does better.
        let sse = |rot: Matrix3<f64>| {
            let t = Similarity::new(a.transform.scale, rot, SVector::zeros());
            let mapped = t.apply(&source);
            let shift = mirrored.centroid().unwrap() - mapped.centroid().unwrap();
            mapped
                .points
                .iter()
                .zip(&mirrored.points)
                .map(|(p, q)| (p + shift - q).norm_squared())
                .sum::<f64>()
        };
        let best = sse(r);
        for axis in [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()] {
            for angle in [-1e-3, 1e-3] {
                let dr = *UnitQuaternion::from_axis_angle(&axis, angle)
                    .to_rotation_matrix()
                    .matrix();
                assert!(sse(dr * r) >= best - 1e-9);
            }
        }
    }
}

#[test]
fn inverse_compose_and_matrices() {
    let mut rng = Rng::new(7);
    let a = random_similarity3(&mut rng);
    let b = random_similarity3(&mut rng);
    let p = Vector3::new(0.3, -1.2, 2.0);
    assert!((a.inverse().apply_point(&a.apply_point(&p)) - p).norm() < 1e-12);
    assert_same_transform(&a.inverse().compose(&a), &Similarity::identity(), 1e-12);
    assert!((a.compose(&b).apply_point(&p) - a.apply_point(&b.apply_point(&p))).norm() < 1e-9);
    assert_same_transform(&a.compose(&b), &b.then(&a), 0.0);
    assert!(
        (a.compose(&b).to_matrix() - a.to_matrix() * b.to_matrix())
            .abs()
            .max()
            < 1e-9
    );
    let h = a.to_matrix() * p.push(1.0);
    assert!((h.xyz() - a.apply_point(&p)).norm() < 1e-9);
    assert_eq!(h[3], 1.0);
    let dynamic = a.to_homogeneous();
    assert!(
        (dynamic - DMatrix::from_fn(4, 4, |i, j| a.to_matrix()[(i, j)]))
            .abs()
            .max()
            == 0.0
    );

    let s = random_similarity2(&mut rng);
    let q = Vector2::new(2.0, 5.0);
    let h = s.to_matrix() * q.push(1.0);
    assert!((h.xy() - s.apply_point(&q)).norm() < 1e-12);
    assert!((s.inverse().apply_point(&s.apply_point(&q)) - q).norm() < 1e-12);
}

#[test]
fn procrustes_distance_is_symmetric_and_similarity_invariant() {
    let mut rng = Rng::new(8);
    let a: Shape2 = random_shape(&mut rng, 40, 1.0);
    let b: Shape2 = random_shape(&mut rng, 40, 1.0);
    let dab = procrustes_distance(&a, &b).unwrap();
    let dba = procrustes_distance(&b, &a).unwrap();
    assert!(dab > 0.1 && dab <= 1.0);
    assert!((dab - dba).abs() < 1e-12, "{dab} vs {dba}");
    let t = random_similarity2(&mut rng);
    let dtab = procrustes_distance(&t.apply(&a), &b).unwrap();
    assert!((dab - dtab).abs() < 1e-12);
    assert!(procrustes_distance(&a, &t.apply(&a)).unwrap() < 1e-9);
}

#[test]
fn degenerate_inputs_are_errors() {
    let mut rng = Rng::new(9);
    let s3: Shape3 = random_shape(&mut rng, 10, 1.0);
    let s2: Shape2 = random_shape(&mut rng, 10, 1.0);

    // Different point counts.
    let short: Shape3 = random_shape(&mut rng, 9, 1.0);
    assert_eq!(
        align(&s3, &short),
        Err(ProcrustesError::PointCountMismatch {
            shape: 1,
            expected: 10,
            found: 9
        })
    );

    // Fewer than three points.
    let two: Shape2 = random_shape(&mut rng, 2, 1.0);
    assert_eq!(
        align(&two, &two),
        Err(ProcrustesError::TooFewPoints {
            found: 2,
            required: 3
        })
    );
    let none: Shape2 = random_shape(&mut rng, 0, 1.0);
    assert!(matches!(
        align(&none, &none),
        Err(ProcrustesError::TooFewPoints { .. })
    ));

    // All points equal (including the rounding of a non-representable centroid).
    let same = Shape2::from_points(vec![Vector2::new(0.1, 0.7); 10], Coordinates::Pixels);
    assert_eq!(
        align(&same, &s2),
        Err(ProcrustesError::ZeroSpread { shape: 0 })
    );
    assert_eq!(
        align(&s2, &same),
        Err(ProcrustesError::ZeroSpread { shape: 1 })
    );
    let zeros = Shape3::from_points(vec![Vector3::zeros(); 10], Coordinates::Pixels);
    assert_eq!(
        align(&zeros, &s3),
        Err(ProcrustesError::ZeroSpread { shape: 0 })
    );
    assert!(matches!(
        align_with(&s3, &zeros, FitKind::Rigid),
        Err(ProcrustesError::ZeroSpread { shape: 1 })
    ));

    // Collinear points in 3D: rotation about the line undetermined.
    let dir = Vector3::new(0.3, -0.5, 0.8);
    let base = Vector3::new(100.0, 20.0, -3.0);
    let line = Shape3::from_points(
        (0..10).map(|i| base + dir * (i as f64 * 0.37)).collect(),
        Coordinates::Pixels,
    );
    for fit in [FitKind::Similarity, FitKind::Rigid] {
        assert_eq!(
            align_with(&line, &s3, fit),
            Err(ProcrustesError::Collinear { shape: 0 })
        );
        assert_eq!(
            align_with(&s3, &line, fit),
            Err(ProcrustesError::Collinear { shape: 1 })
        );
    }
    // ... but a translation-and-scale fit of a line is fine.
    assert!(align_with(&line, &line, FitKind::TranslationScale).is_ok());
    // Collinear points in 2D determine the rotation.
    let line2 = line.xy();
    let t = random_similarity2(&mut rng);
    assert_same_transform(&align(&line2, &t.apply(&line2)).unwrap(), &t, 1e-9);

    // Non-finite coordinates, in either shape.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut b = s3.clone();
        b.points[4][1] = bad;
        assert_eq!(
            align(&b, &s3),
            Err(ProcrustesError::NonFinite { shape: 0, point: 4 })
        );
        assert_eq!(
            align(&s3, &b),
            Err(ProcrustesError::NonFinite { shape: 1, point: 4 })
        );
    }

    // Orthogonal 2D shapes (zero cross-covariance): rotation undetermined.
    let sq = [
        Vector2::new(1.0, 0.0),
        Vector2::new(-1.0, 0.0),
        Vector2::new(0.0, 1.0),
        Vector2::new(0.0, -1.0),
    ];
    let tgt = [
        Vector2::new(1.0, 0.0),
        Vector2::new(-1.0, 0.0),
        Vector2::new(0.0, -1.0),
        Vector2::new(0.0, 1.0),
    ];
    // Source x-axis pair maps to x-axis, y pair swapped: a = 2 - 2 = 0, b = 0.
    assert_eq!(
        align_points(&sq, &tgt, FitKind::Similarity),
        Err(ProcrustesError::RotationUndetermined)
    );
}

#[test]
fn results_are_never_nan() {
    // Small, near-degenerate but valid shapes give finite transforms.
    let pts = vec![
        Vector2::new(0.0, 0.0),
        Vector2::new(1e-6, 0.0),
        Vector2::new(0.0, 1e-6),
    ];
    let s = Shape2::from_points(pts, Coordinates::Pixels);
    let t = Similarity::from_angle(3.0, 0.5, Vector2::new(1.0, 1.0));
    let a = align(&s, &t.apply(&s)).unwrap();
    assert!(a.scale.is_finite() && a.rotation.iter().all(|v| v.is_finite()));
    assert_same_transform(&a, &t, 1e-6);
}

// ---------------------------------------------------------------- GPA

fn gpa_of_copies<const D: usize>(
    base: &Shape<D>,
    transforms: &[Similarity<D>],
    options: &GpaOptions,
) {
    let copies: Vec<Shape<D>> = transforms.iter().map(|t| t.apply(base)).collect();
    let r = generalized_procrustes(&copies, options).unwrap();
    assert!(r.converged);
    assert!(r.iterations <= 3, "{} iterations", r.iterations);
    // The mean is the base shape up to similarity ...
    let a = align_with(&r.mean, base, FitKind::Similarity).unwrap();
    assert!(a.procrustes_distance < 1e-9, "{}", a.procrustes_distance);
    assert!(a.rms < 1e-9 * centroid_size(base));
    // ... centred, of unit size ...
    assert!(r.mean.centroid().unwrap().norm() < 1e-12);
    assert!((centroid_size(&r.mean) - 1.0).abs() < 1e-12);
    // ... and every aligned copy equals it.
    for ((aligned, t), input) in r.aligned.iter().zip(&r.transforms).zip(&copies) {
        assert!(max_point_distance(aligned, &r.mean) < 1e-9);
        assert!(max_point_distance(&t.apply(input), aligned) < 1e-12);
        assert!(max_point_distance(&t.inverse().apply(aligned), input) < 1e-9);
    }
}

/// GPA of 30 random similarities of a random shape of `n` points, with each of `options`.
fn gpa_of_random_copies<const D: usize>(
    seed: u64,
    n: usize,
    random_similarity: fn(&mut Rng) -> Similarity<D>,
    options: &[GpaOptions],
) {
    let mut rng = Rng::new(seed);
    let base: Shape<D> = random_shape(&mut rng, n, 20.0);
    let ts: Vec<_> = (0..30).map(|_| random_similarity(&mut rng)).collect();
    for o in options {
        gpa_of_copies(&base, &ts, o);
    }
}

/// The default options, then with the tangent projection, then with a rigid fit.
fn gpa_variants() -> [GpaOptions; 3] {
    let tangent = GpaOptions {
        tangent_projection: true,
        ..Default::default()
    };
    let rigid = GpaOptions {
        fit: FitKind::Rigid,
        ..Default::default()
    };
    [GpaOptions::default(), tangent, rigid]
}

#[test]
fn gpa_of_transformed_copies_returns_the_shape_2d() {
    gpa_of_random_copies(10, 73, random_similarity2, &gpa_variants());
}

#[test]
fn gpa_of_transformed_copies_returns_the_shape_3d() {
    gpa_of_random_copies(11, 58, random_similarity3, &gpa_variants()[..2]);
}

fn noisy_set<const D: usize>(
    rng: &mut Rng,
    base: &Shape<D>,
    count: usize,
    noise: f64,
    transform: impl Fn(&mut Rng) -> Similarity<D>,
) -> Vec<Shape<D>> {
    (0..count)
        .map(|_| {
            let mut s = base.clone();
            for p in &mut s.points {
                *p += SVector::<f64, D>::from_fn(|_, _| rng.normal() * noise);
            }
            transform(rng).apply(&s)
        })
        .collect()
}

fn dot<const D: usize>(a: &Shape<D>, b: &Shape<D>) -> f64 {
    a.points.iter().zip(&b.points).map(|(p, q)| p.dot(q)).sum()
}

#[test]
fn gpa_alignment_properties_with_noise() {
    let mut rng = Rng::new(12);
    let base: Shape2 = random_shape(&mut rng, 40, 10.0);
    let shapes = noisy_set(&mut rng, &base, 50, 0.5, random_similarity2);

    // Similarity fit: each aligned shape x is the orthogonal projection of the normalised
    // input onto the mean's ray family, so (x - mean) ⊥ x, i.e. x·mean = |x|².
    let r = generalized_procrustes(&shapes, &GpaOptions::default()).unwrap();
    assert!(r.converged && r.iterations > 1);
    for a in &r.aligned {
        assert!((dot(a, &r.mean) - dot(a, a)).abs() < 1e-12);
        assert!(centroid_size(a) < 1.0);
        assert!(a.centroid().unwrap().norm() < 1e-12);
    }
    // The mean is the (normalised) average of the aligned shapes.
    let mut avg = vec![Vector2::zeros(); base.len()];
    for a in &r.aligned {
        for (m, p) in avg.iter_mut().zip(&a.points) {
            *m += p;
        }
    }
    let avg = Shape2::from_points(avg, Coordinates::Pixels);
    assert!(procrustes_distance(&avg, &r.mean).unwrap() < 1e-8);
    // Its orientation is the first shape's: the best rotation from the mean onto the first
    // input is the identity.
    let to_first = align(&r.mean, &shapes[0]).unwrap();
    assert!((to_first.rotation - Matrix2::identity()).abs().max() < 1e-8);

    // Tangent projection: x·mean = 1 for every aligned shape.
    let opts = GpaOptions {
        tangent_projection: true,
        ..Default::default()
    };
    let r = generalized_procrustes(&shapes, &opts).unwrap();
    assert!(r.converged);
    for (a, (t, s)) in r.aligned.iter().zip(r.transforms.iter().zip(&shapes)) {
        assert!((dot(a, &r.mean) - 1.0).abs() < 1e-12, "{}", dot(a, &r.mean));
        assert!(centroid_size(a) > 1.0);
        assert!(max_point_distance(&t.apply(s), a) < 1e-12);
    }

    // Rigid fit: aligned shapes keep unit size.
    let opts = GpaOptions {
        fit: FitKind::Rigid,
        ..Default::default()
    };
    let r = generalized_procrustes(&shapes, &opts).unwrap();
    for a in &r.aligned {
        assert!((centroid_size(a) - 1.0).abs() < 1e-12);
    }
}

#[test]
fn gpa_3d_mean_keeps_reference_orientation() {
    let mut rng = Rng::new(13);
    let base: Shape3 = random_shape(&mut rng, 30, 10.0);
    let shapes = noisy_set(&mut rng, &base, 40, 0.3, random_similarity3);
    let r = generalized_procrustes(&shapes, &GpaOptions::default()).unwrap();
    assert!(r.converged);
    let to_first = align(&r.mean, &shapes[0]).unwrap();
    assert!((to_first.rotation - Matrix3::identity()).abs().max() < 1e-8);
    // Aligned shapes agree with the mean to about the noise level.
    let a = align(&r.mean, &base).unwrap();
    assert!(procrustes_distance(&a.apply(&r.mean), &base).unwrap() < 0.05);
}

#[test]
fn gpa_errors() {
    let mut rng = Rng::new(14);
    let opts = GpaOptions::default();
    assert_eq!(
        generalized_procrustes::<2>(&[], &opts),
        Err(ProcrustesError::NoShapes)
    );
    let a: Shape2 = random_shape(&mut rng, 10, 1.0);
    let b: Shape2 = random_shape(&mut rng, 11, 1.0);
    assert_eq!(
        generalized_procrustes(&[a.clone(), a.clone(), b], &opts),
        Err(ProcrustesError::PointCountMismatch {
            shape: 2,
            expected: 10,
            found: 11
        })
    );
    let mut bad = a.clone();
    bad.points[3][0] = f64::NAN;
    assert_eq!(
        generalized_procrustes(&[a.clone(), bad], &opts),
        Err(ProcrustesError::NonFinite { shape: 1, point: 3 })
    );
    let same = Shape2::from_points(vec![Vector2::new(2.0, 2.0); 10], Coordinates::Pixels);
    assert_eq!(
        generalized_procrustes(&[a.clone(), same], &opts),
        Err(ProcrustesError::ZeroSpread { shape: 1 })
    );
    let two: Shape2 = random_shape(&mut rng, 2, 1.0);
    assert!(matches!(
        generalized_procrustes(&[two.clone(), two], &opts),
        Err(ProcrustesError::TooFewPoints { .. })
    ));
    let line = Shape3::from_points(
        (0..5)
            .map(|i| Vector3::new(1.0, 2.0, 3.0) * i as f64)
            .collect(),
        Coordinates::Pixels,
    );
    let s3: Shape3 = random_shape(&mut rng, 5, 1.0);
    assert_eq!(
        generalized_procrustes(&[s3, line], &opts),
        Err(ProcrustesError::Collinear { shape: 1 })
    );
    for bad_opts in [
        GpaOptions {
            tolerance: f64::NAN,
            ..opts
        },
        GpaOptions {
            tolerance: -1.0,
            ..opts
        },
        GpaOptions {
            max_iterations: 0,
            ..opts
        },
    ] {
        assert!(matches!(
            generalized_procrustes(&[a.clone(), a.clone()], &bad_opts),
            Err(ProcrustesError::InvalidOptions(_))
        ));
    }
    // Hitting the iteration limit is reported, not an error.
    let shapes = noisy_set(&mut rng, &a, 10, 0.2, random_similarity2);
    let r = generalized_procrustes(
        &shapes,
        &GpaOptions {
            max_iterations: 1,
            tolerance: 0.0,
            ..opts
        },
    )
    .unwrap();
    assert_eq!(r.iterations, 1);
    assert!(!r.converged);
}

// ---------------------------------------------------------------- PCA

fn random_orthonormal(rng: &mut Rng, d: usize, m: usize) -> DMatrix<f64> {
    DMatrix::from_fn(d, m, |_, _| rng.normal()).qr().q()
}

/// Samples `mean ± c σₖ φₖ` whose unbiased covariance is exactly `Σ σₖ² φₖ φₖᵀ`.
fn symmetric_samples(mean: &DVector<f64>, modes: &DMatrix<f64>, sigmas: &[f64]) -> DMatrix<f64> {
    let n = 2 * sigmas.len();
    let c = ((n - 1) as f64 / 2.0).sqrt();
    let mut x = DMatrix::zeros(mean.len(), n);
    for (k, s) in sigmas.iter().enumerate() {
        let v = modes.column(k) * (c * s);
        x.set_column(2 * k, &(mean + &v));
        x.set_column(2 * k + 1, &(mean - &v));
    }
    x
}

fn assert_modes(pca: &Pca, modes: &DMatrix<f64>, sigmas: &[f64]) {
    assert_eq!(pca.n_modes(), sigmas.len());
    for (k, s) in sigmas.iter().enumerate() {
        let var = s * s;
        assert!(
            (pca.eigenvalues[k] - var).abs() < 1e-9 * var,
            "eigenvalue {k}: {} vs {var}",
            pca.eigenvalues[k]
        );
        let d = pca.components.column(k).dot(&modes.column(k)).abs();
        assert!(d > 1.0 - 1e-9, "mode {k}: |dot| = {d}");
        assert!((pca.std_devs()[k] - s).abs() < 1e-9 * s);
    }
    let total: f64 = sigmas.iter().map(|s| s * s).sum();
    assert!((pca.total_variance - total).abs() < 1e-9 * total);
    let gram = pca.components.tr_mul(&pca.components);
    assert!(
        (gram - DMatrix::identity(sigmas.len(), sigmas.len()))
            .abs()
            .max()
            < 1e-9
    );
}

#[test]
fn pca_recovers_known_modes_both_routes() {
    let mut rng = Rng::new(20);
    let sigmas = [5.0, 3.0, 2.0, 1.0, 0.5];
    // d = 50 > n = 10: automatic Gram route, and the direct route forced.
    let d = 50;
    let modes = random_orthonormal(&mut rng, d, sigmas.len());
    let mean = DVector::from_fn(d, |_, _| rng.normal() * 10.0);
    let x = symmetric_samples(&mean, &modes, &sigmas);
    for method in [PcaMethod::Auto, PcaMethod::Gram, PcaMethod::Direct] {
        let opts = PcaOptions {
            method,
            ..Default::default()
        };
        let pca = Pca::from_columns_with(&x, &opts).unwrap();
        assert!((&pca.mean - &mean).abs().max() < 1e-12);
        assert_modes(&pca, &modes, &sigmas);
        assert!((pca.retained_fraction() - 1.0).abs() < 1e-12);
    }
    // d = 8 <= n = 10: automatic direct route, and the Gram route forced.
    let d = 8;
    let modes = random_orthonormal(&mut rng, d, sigmas.len());
    let mean = DVector::from_fn(d, |_, _| rng.normal());
    let x = symmetric_samples(&mean, &modes, &sigmas);
    for method in [PcaMethod::Auto, PcaMethod::Gram, PcaMethod::Direct] {
        let opts = PcaOptions {
            method,
            ..Default::default()
        };
        assert_modes(&Pca::from_columns_with(&x, &opts).unwrap(), &modes, &sigmas);
    }
}

#[test]
fn pca_population_normalisation() {
    let mut rng = Rng::new(21);
    let sigmas = [2.0, 1.0];
    let modes = random_orthonormal(&mut rng, 6, 2);
    let x = symmetric_samples(&DVector::zeros(6), &modes, &sigmas);
    let n = x.ncols() as f64;
    let opts = PcaOptions {
        normalisation: CovarianceNorm::Population,
        ..Default::default()
    };
    let pca = Pca::from_columns_with(&x, &opts).unwrap();
    for (k, s) in sigmas.iter().enumerate() {
        let expected = s * s * (n - 1.0) / n;
        assert!((pca.eigenvalues[k] - expected).abs() < 1e-12);
    }
}

#[test]
fn pca_gram_route_equals_direct_route() {
    let mut rng = Rng::new(22);
    let (d, n) = (60, 50);
    // Distinct variances per coordinate direction, so eigenvalues are well separated.
    let scales: Vec<f64> = (0..d).map(|i| 1.0 + 0.2 * i as f64).collect();
    let x = DMatrix::from_fn(d, n, |i, _| rng.normal() * scales[i]);
    let gram = Pca::from_columns_with(
        &x,
        &PcaOptions {
            method: PcaMethod::Gram,
            ..Default::default()
        },
    )
    .unwrap();
    let auto = Pca::from_columns(&x).unwrap();
    assert_eq!(gram, auto, "d > n must choose the Gram route");
    let direct = Pca::from_columns_with(
        &x,
        &PcaOptions {
            method: PcaMethod::Direct,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(gram.n_modes(), n - 1);
    assert_eq!(direct.n_modes(), n - 1);
    assert!((gram.total_variance - direct.total_variance).abs() < 1e-12 * gram.total_variance);
    for k in 0..n - 1 {
        let (a, b) = (gram.eigenvalues[k], direct.eigenvalues[k]);
        assert!((a - b).abs() < 1e-9 * a, "eigenvalue {k}: {a} vs {b}");
        let dot = gram
            .components
            .column(k)
            .dot(&direct.components.column(k))
            .abs();
        assert!(dot > 1.0 - 1e-9, "mode {k}: {dot}");
    }
}

#[test]
fn pca_project_reconstruct_round_trip() {
    let mut rng = Rng::new(23);
    let (d, n) = (40, 12);
    let x = DMatrix::from_fn(d, n, |_, _| rng.normal());
    let pca = Pca::from_columns(&x).unwrap();
    assert_eq!(pca.n_modes(), n - 1);
    assert_eq!(pca.dim(), d);
    // Training samples are in the span: exact round trip.
    for j in 0..n {
        let s = x.column(j).into_owned();
        let b = pca.project(&s).unwrap();
        let back = pca.reconstruct(&b).unwrap();
        assert!((back - &s).abs().max() < 1e-12);
    }
    // Any in-span vector: parameters come back exactly.
    let b = DVector::from_fn(n - 1, |_, _| rng.normal());
    let v = pca.reconstruct(&b).unwrap();
    assert!((pca.project(&v).unwrap() - &b).abs().max() < 1e-12);
    // The parameters of the training set have the eigenvalues as variances.
    let params = pca.project_columns(&x).unwrap();
    for k in 0..n - 1 {
        let var = params.row(k).norm_squared() / (n - 1) as f64;
        assert!((var - pca.eigenvalues[k]).abs() < 1e-9 * pca.eigenvalues[k]);
        assert!(params.row(k).sum().abs() < 1e-9);
    }
    // The parameters of a sample are its coordinates in the mode basis.
    let direct = pca.components.tr_mul(&(x.column(0) - &pca.mean));
    assert_eq!(pca.project(&x.column(0).into_owned()).unwrap(), direct);
}

#[test]
fn pca_truncation() {
    let mut rng = Rng::new(24);
    let sigmas = [5.0, 3.0, 2.0, 1.0, 0.5]; // variances 25, 9, 4, 1, 0.25; total 39.25
    let modes = random_orthonormal(&mut rng, 30, 5);
    let x = symmetric_samples(&DVector::zeros(30), &modes, &sigmas);
    let full = Pca::from_columns(&x).unwrap();
    let total = 39.25;
    for (fraction, count) in [
        (0.1, 1),
        (0.5, 1),
        (25.0 / total, 1),
        (0.7, 2),
        (34.0 / total, 2),
        (0.9, 3),
        (0.97, 4),
        (0.999, 5),
        (1.0, 5),
    ] {
        assert_eq!(
            full.modes_for_fraction(fraction).unwrap(),
            count,
            "{fraction}"
        );
        let opts = PcaOptions {
            truncation: Truncation::Fraction(fraction),
            ..Default::default()
        };
        let t = Pca::from_columns_with(&x, &opts).unwrap();
        assert_eq!(t.n_modes(), count, "{fraction}");
        assert_eq!(t.components.ncols(), count);
        assert!((t.total_variance - total).abs() < 1e-9);
        assert!(t.retained_fraction() >= fraction - 1e-9);
        assert_eq!(
            full.truncated_to_fraction(fraction).unwrap().n_modes(),
            count
        );
    }
    let opts = PcaOptions {
        truncation: Truncation::Count(2),
        ..Default::default()
    };
    let t = Pca::from_columns_with(&x, &opts).unwrap();
    assert_eq!(t.n_modes(), 2);
    assert!((t.retained_fraction() - 34.0 / total).abs() < 1e-12);
    assert_eq!(full.truncated(100).n_modes(), 5);
    assert_eq!(full.truncated(3).eigenvalues.len(), 3);
    assert_eq!(full.truncated(3).components, full.components.columns(0, 3));
}

#[test]
fn pca_constant_samples_have_no_modes() {
    let x = DMatrix::from_element(5, 4, 2.5);
    let pca = Pca::from_columns(&x).unwrap();
    assert_eq!(pca.n_modes(), 0);
    assert_eq!(pca.total_variance, 0.0);
    assert_eq!(pca.retained_fraction(), 1.0);
    let b = pca.project(&DVector::from_element(5, 1.0)).unwrap();
    assert_eq!(b.len(), 0);
    assert_eq!(pca.reconstruct(&b).unwrap(), DVector::from_element(5, 2.5));
}

#[test]
fn pca_errors() {
    let ok = DMatrix::from_fn(4, 3, |i, j| (i * j) as f64 + i as f64);
    assert_eq!(
        Pca::from_columns(&DMatrix::zeros(4, 0)),
        Err(PcaError::NoSamples)
    );
    assert_eq!(
        Pca::from_samples(&[], &PcaOptions::default()),
        Err(PcaError::NoSamples)
    );
    assert_eq!(
        Pca::from_columns(&DMatrix::zeros(4, 1)),
        Err(PcaError::TooFewSamples { found: 1 })
    );
    assert_eq!(
        Pca::from_columns(&DMatrix::zeros(0, 3)),
        Err(PcaError::ZeroDimension)
    );
    assert_eq!(
        Pca::from_samples(
            &[DVector::zeros(3), DVector::zeros(3), DVector::zeros(2)],
            &PcaOptions::default()
        ),
        Err(PcaError::DimensionMismatch {
            index: 2,
            expected: 3,
            found: 2
        })
    );
    for bad in [f64::NAN, f64::INFINITY] {
        let mut x = ok.clone();
        x[(2, 1)] = bad;
        assert_eq!(
            Pca::from_columns(&x),
            Err(PcaError::NonFinite {
                sample: 1,
                element: 2
            })
        );
    }
    let pca = Pca::from_columns(&ok).unwrap();
    for f in [0.0, -0.1, 1.5, f64::NAN, f64::INFINITY] {
        let opts = PcaOptions {
            truncation: Truncation::Fraction(f),
            ..Default::default()
        };
        assert!(matches!(
            Pca::from_columns_with(&ok, &opts),
            Err(PcaError::InvalidFraction(_))
        ));
        assert!(matches!(
            pca.modes_for_fraction(f),
            Err(PcaError::InvalidFraction(_))
        ));
    }
    assert!(matches!(
        pca.project(&DVector::zeros(5)),
        Err(PcaError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        pca.reconstruct(&DVector::zeros(pca.n_modes() + 1)),
        Err(PcaError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        pca.project_columns(&DMatrix::zeros(3, 2)),
        Err(PcaError::DimensionMismatch { .. })
    ));
}

#[test]
fn pca_from_samples_matches_from_columns() {
    let mut rng = Rng::new(25);
    let samples: Vec<DVector<f64>> = (0..7)
        .map(|_| DVector::from_fn(5, |_, _| rng.normal()))
        .collect();
    let m = DMatrix::from_columns(&samples);
    assert_eq!(
        Pca::from_samples(&samples, &PcaOptions::default()).unwrap(),
        Pca::from_columns(&m).unwrap()
    );
}

#[test]
fn similarity_matrix_types() {
    // The 2D homogeneous matrix of a known transform.
    let t = Similarity::from_angle(2.0, std::f64::consts::FRAC_PI_2, Vector2::new(3.0, 4.0));
    let m = t.to_matrix();
    let expected = nalgebra::Matrix3::new(0.0, -2.0, 3.0, 2.0, 0.0, 4.0, 0.0, 0.0, 1.0);
    assert!((m - expected).abs().max() < 1e-15);
    let r: SMatrix<f64, 2, 2> = t.rotation;
    assert!((r.determinant() - 1.0).abs() < 1e-15);
}

// ---------------------------------------------------------------- never NaN (property)

mod never_nan {
    use super::*;
    use proptest::prelude::*;

    fn finite<const D: usize>(t: &Similarity<D>) -> bool {
        t.scale.is_finite()
            && t.scale > 0.0
            && t.rotation.iter().all(|v| v.is_finite())
            && t.translation.iter().all(|v| v.is_finite())
    }

    proptest! {
        // Small integer coordinates make coincident, collinear and coplanar sets common.
        #[test]
        fn align_is_finite_or_an_error(
            pts in prop::collection::vec((-2i32..3, -2i32..3, -2i32..3, -2i32..3, -2i32..3, -2i32..3), 0..8),
            fit in prop::sample::select(vec![FitKind::Similarity, FitKind::Rigid, FitKind::TranslationScale, FitKind::Translation]),
        ) {
            let src3: Vec<Vector3<f64>> = pts.iter().map(|p| Vector3::new(p.0 as f64, p.1 as f64, p.2 as f64)).collect();
            let tgt3: Vec<Vector3<f64>> = pts.iter().map(|p| Vector3::new(p.3 as f64, p.4 as f64, p.5 as f64)).collect();
            if let Ok(a) = align_points(&src3, &tgt3, fit) {
                prop_assert!(finite(&a.transform));
                prop_assert!((a.transform.rotation.determinant() - 1.0).abs() < 1e-9);
                prop_assert!(a.sum_squared_error.is_finite() && a.procrustes_distance.is_finite());
            }
            let src2: Vec<Vector2<f64>> = src3.iter().map(|p| p.xy()).collect();
            let tgt2: Vec<Vector2<f64>> = tgt3.iter().map(|p| p.xy()).collect();
            if let Ok(a) = align_points(&src2, &tgt2, fit) {
                prop_assert!(finite(&a.transform));
                prop_assert!((a.transform.rotation.determinant() - 1.0).abs() < 1e-9);
                prop_assert!(a.sum_squared_error.is_finite() && a.procrustes_distance.is_finite());
            }
            let shapes: Vec<Shape2> = [src2, tgt2]
                .into_iter()
                .map(|p| Shape2::from_points(p, Coordinates::Pixels))
                .collect();
            if let Ok(r) = generalized_procrustes(&shapes, &GpaOptions { fit, ..Default::default() }) {
                prop_assert!(r.mean.points.iter().all(|p| p.iter().all(|v| v.is_finite())));
                prop_assert!(r.transforms.iter().all(finite));
            }
        }
    }
}
