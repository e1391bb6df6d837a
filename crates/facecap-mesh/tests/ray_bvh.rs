//! The BVH gives exactly the brute-force ray cast's answer (triangle, t) on the sample
//! puppet and on a random triangle soup, for rays that hit, graze and miss, including
//! rays parallel to a box's faces and lying in them (the puppet's midline).

use facecap_core::rng::Rng;
use facecap_mesh::{Bvh, Ray, TriMesh};
use nalgebra::Vector3;

fn check(mesh: &TriMesh, rays: &[Ray]) -> usize {
    let bvh = Bvh::build(mesh);
    let mut hits = 0;
    for (i, r) in rays.iter().enumerate() {
        let (a, b) = (mesh.raycast(r), bvh.raycast(mesh, r));
        match (a, b) {
            (None, None) => {}
            (Some(a), Some(b)) => {
                hits += 1;
                assert_eq!(a.triangle, b.triangle, "ray {i}");
                assert_eq!(a.t, b.t, "ray {i}");
            }
            _ => panic!("ray {i}: brute force {a:?}, BVH {b:?}"),
        }
    }
    hits
}

#[test]
fn bvh_matches_the_brute_force_cast() {
    let mut rng = Rng::new(11);
    // The sample puppet, rays from all round towards points near its surface.
    let mesh = TriMesh::load_obj(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/puppet/head.obj"
    ))
    .unwrap();
    let n = mesh.positions.len();
    let rays: Vec<Ray> = (0..600)
        .map(|_| {
            let target = mesh.positions[rng.below(n as u64) as usize]
                + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 3.0;
            let origin = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize() * 800.0;
            Ray {
                origin,
                direction: target - origin,
            }
        })
        .collect();
    let hits = check(&mesh, &rays);
    assert!(hits > 300 && hits < 600, "{hits} of 600 hit");
    // Axis-aligned rays (zero direction components) through the middle.
    let axis: Vec<Ray> = (0..3)
        .flat_map(|k| {
            [1.0, -1.0].map(|s| {
                let mut d = Vector3::zeros();
                d[k] = s;
                Ray {
                    origin: -d * 500.0 + Vector3::new(0.0, -20.0, 10.0),
                    direction: d,
                }
            })
        })
        .collect();
    assert!(check(&mesh, &axis) >= 4);
    // Rays in the midline plane (direction x exactly 0) at its vertices, which lie on
    // the faces of their triangles' boxes.
    let midline: Vec<Ray> = mesh
        .positions
        .iter()
        .filter(|p| p.x == 0.0 && p.z > 0.0)
        .map(|p| {
            let origin = Vector3::new(0.0, 0.0, 900.0);
            Ray {
                origin,
                direction: p - origin,
            }
        })
        .collect();
    assert!(midline.len() > 20);
    assert!(check(&mesh, &midline) == midline.len());
    // A random soup.
    let pts: Vec<Vector3<f64>> = (0..900)
        .map(|_| Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 10.0)
        .collect();
    let tris: Vec<[u32; 3]> = (0..300).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let soup = TriMesh::from_triangles(pts, tris).unwrap();
    let rays: Vec<Ray> = (0..500)
        .map(|_| Ray {
            origin: Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 30.0,
            direction: Vector3::new(rng.normal(), rng.normal(), rng.normal()),
        })
        .collect();
    check(&soup, &rays);
    // An empty mesh has nothing to hit.
    let empty = TriMesh::from_triangles(vec![], vec![]).unwrap();
    assert!(Bvh::build(&empty).raycast(&empty, &rays[0]).is_none());
}
