use super::*;

/// A rectangle `[x0, x1] × [y0, y1]` (pixel coordinates) as two triangles at `iz`.
fn rect(x0: f64, y0: f64, x1: f64, y1: f64, iz: f64, s: Sampling) -> Vec<GridVertex> {
    [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        .iter()
        .map(|&(x, y)| {
            let (u, v) = s.to_grid(x, y);
            GridVertex { u, v, iz }
        })
        .collect()
}

fn quads(n: u32) -> Vec<[u32; 3]> {
    (0..n)
        .flat_map(|q| {
            let o = 4 * q;
            [[o, o + 1, o + 2], [o, o + 2, o + 3]]
        })
        .collect()
}

/// Covered fraction and nearest triangle per pixel.
fn coverage(w: u32, h: u32, s: Sampling, band: u32, verts: &[GridVertex]) -> Vec<(f32, u32)> {
    let v: Vec<Option<GridVertex>> = verts.iter().copied().map(Some).collect();
    let tris = quads(verts.len() as u32 / 4);
    rasterize(w, h, s, band, &v, &tris, (0.0, u32::MAX), |_, _, c| {
        let covered: u32 = c.seen.iter().map(|g| g.samples).sum();
        assert_eq!(covered + c.background, c.samples);
        let first = c
            .seen
            .iter()
            .max_by_key(|g| g.samples)
            .map_or(u32::MAX, |g| g.triangle);
        (covered as f32 / c.samples as f32, first)
    })
}

#[test]
fn msaa4_offsets_are_the_standard_pattern() {
    let o = Sampling::msaa4().offsets();
    let want = [
        [0.375, 0.125],
        [0.875, 0.375],
        [0.125, 0.625],
        [0.625, 0.875],
    ];
    assert_eq!(o.len(), 4);
    for (a, b) in o.iter().zip(want) {
        assert_eq!([a[0] + 0.5, a[1] + 0.5], b);
    }
    assert_eq!(Sampling::grid(3).samples(), 9);
    assert_eq!(Sampling::grid(1).offsets(), vec![[0.0, 0.0]]);
}

#[test]
fn partial_coverage_is_the_fraction_of_samples_inside() {
    // A vertical edge at x = 10.0 (pixel coordinates) cuts pixel 10 through its centre:
    // the grid covers half its columns, the multisample pattern the two samples left of
    // 0.5 (0.375 and 0.125).
    for s in [Sampling::grid(4), Sampling::msaa4(), Sampling::grid(2)] {
        let f = coverage(20, 6, s, 4, &rect(-1.0, -1.0, 10.0, 7.0, 1.0, s));
        let at = |x: usize| f[2 * 20 + x].0;
        assert_eq!(at(9), 1.0, "{s:?}");
        assert_eq!(at(10), 0.5, "{s:?}");
        assert_eq!(at(11), 0.0, "{s:?}");
    }
    // An edge at x = 10.3: pixel 10's samples lie at x = 9.625, 9.875, 10.125 and 10.375
    // (in both sub-grids), three of them left of the edge.
    let s = Sampling::msaa4();
    let f = coverage(20, 6, s, 4, &rect(-1.0, -1.0, 10.3, 7.0, 1.0, s));
    assert_eq!(f[2 * 20 + 10].0, 0.75);
    let g = Sampling::grid(4);
    let f = coverage(20, 6, g, 4, &rect(-1.0, -1.0, 10.3, 7.0, 1.0, g));
    assert_eq!(f[2 * 20 + 10].0, 0.75);
}

#[test]
fn nearer_surface_wins_and_bands_do_not_matter() {
    for s in [Sampling::grid(2), Sampling::msaa4()] {
        let mut v = rect(-1.0, -1.0, 30.0, 30.0, 0.1, s); // far, triangles 0, 1
        v.extend(rect(5.0, 5.0, 12.0, 12.0, 0.5, s)); // near, triangles 2, 3
        v.extend(rect(0.0, 0.0, 20.0, 20.0, 0.2, s)); // middle, drawn last
        let f = coverage(24, 24, s, 3, &v);
        assert!(f[8 * 24 + 8].1 == 2 || f[8 * 24 + 8].1 == 3);
        assert!(f[15 * 24 + 15].1 == 4 || f[15 * 24 + 15].1 == 5);
        assert!(f[22 * 24 + 22].1 <= 1);
        for band in [1, 7, 24, 100] {
            assert_eq!(coverage(24, 24, s, band, &v), f, "band {band}");
        }
    }
}

#[test]
fn shared_edges_leave_no_cracks() {
    // A fan of thin triangles around a centre covers a disc: every sample inside is seen
    // by exactly one triangle's z-test win (same depth: the first drawn keeps it), and
    // no sample near the shared edges is missed.
    let s = Sampling::msaa4();
    let (cx, cy, r) = (16.3, 15.7, 40.0);
    let n = 37;
    let mut v = vec![{
        let (u, vv) = s.to_grid(cx, cy);
        Some(GridVertex { u, v: vv, iz: 1.0 })
    }];
    for k in 0..n {
        let a = k as f64 / n as f64 * std::f64::consts::TAU;
        let (u, vv) = s.to_grid(cx + r * a.cos(), cy + r * a.sin());
        v.push(Some(GridVertex { u, v: vv, iz: 1.0 }));
    }
    let tris: Vec<[u32; 3]> = (0..n).map(|k| [0, 1 + k, 1 + (k + 1) % n]).collect();
    let f = rasterize(32, 32, s, 8, &v, &tris, 0u32, |_, _, c| c.background);
    assert!(
        f.iter().all(|&bg| bg == 0),
        "a sample inside the fan saw nothing"
    );
}

#[test]
fn barycentrics_are_perspective_correct() {
    // One triangle with depths 1 and 3 along x: at the screen midpoint of the edge, the
    // perspective-correct weight of the near corner is iz_a / (iz_a + iz_b) = 0.75.
    let s = Sampling::grid(1);
    let p = |x: f64, y: f64, z: f64| {
        let (u, v) = s.to_grid(x, y);
        Some(GridVertex { u, v, iz: 1.0 / z })
    };
    let v = vec![p(0.0, 0.0, 1.0), p(40.0, 0.0, 3.0), p(0.0, 40.0, 1.0)];
    let f = rasterize(41, 41, s, 8, &v, &[[0, 1, 2]], None, |_, _, c| {
        c.seen.first().map(|g| g.mean_bary())
    });
    let b = f[20].expect("pixel (20, 0) is on the triangle");
    let near = b[0] + b[2];
    assert!((near - 0.75).abs() < 1e-6, "{b:?}");
}

#[test]
fn srgb_encoding_matches_the_standard() {
    assert_eq!(linear_to_srgb8(0.0), 0);
    assert_eq!(linear_to_srgb8(1.0), 255);
    assert_eq!(linear_to_srgb8(0.5), 188); // 0.7354 * 255
    assert_eq!(linear_to_srgb8(0.002), 7); // linear segment: 12.92 * 0.002 * 255
    assert_eq!(linear_to_srgb8(f32::NAN), 0);
    assert_eq!(quantize(0.5), 128);
    // The table agrees with the formula everywhere.
    for i in 0..=100_000 {
        let v = i as f32 / 100_000.0;
        let direct = (srgb_encode(v) * 255.0 + 0.5) as u8;
        assert_eq!(linear_to_srgb8(v), direct, "{v}");
    }
    assert_eq!(linear_to_srgb8(-1.0), 0);
    assert_eq!(linear_to_srgb8(7.0), 255);
}

#[test]
fn texture_lookup_is_bilinear_and_clamped() {
    let t = Texture {
        width: 2,
        height: 1,
        data: vec![[0.0; 3], [1.0; 3]],
    };
    assert_eq!(t.sample(0.5, 0.5)[0], 0.5);
    assert_eq!(t.sample(0.0, 0.5)[0], 0.0);
    assert_eq!(t.sample(1.0, 0.5)[0], 1.0);
    assert_eq!(
        Texture::constant([0.2, 0.3, 0.4]).sample(0.7, 0.1),
        [0.2, 0.3, 0.4]
    );
}
