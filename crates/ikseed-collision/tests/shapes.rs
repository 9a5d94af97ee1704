//! Pairs of primitive and hull shapes with known answers, and property tests of the narrow phase
//! against parry's own pairwise queries.
//!
//! The probe is a robot with one link on a floating joint (its shape is the first shape of a
//! pair); the second shape is an environment object. `q = [x, y, z, roll, pitch, yaw]` places the
//! probe.

use std::path::Path;
use std::sync::Arc;

use ikseed_collision::{CollisionChecker, Environment};
use ikseed_kinematics::glam::{DAffine3, DMat3, DQuat, DVec3};
use ikseed_kinematics::math::{pose_from_xyz_rpy, rotation_from_rpy};
use ikseed_kinematics::{Geometry, LoadOptions, Model};
use parry3d_f64::query;
use proptest::prelude::*;

fn urdf_geometry(g: &Geometry) -> String {
    match g {
        Geometry::Box { size } => format!("<box size=\"{} {} {}\"/>", size.x, size.y, size.z),
        Geometry::Sphere { radius } => format!("<sphere radius=\"{radius}\"/>"),
        Geometry::Cylinder { radius, length } => format!("<cylinder radius=\"{radius}\" length=\"{length}\"/>"),
        Geometry::Capsule { radius, length } => format!("<capsule radius=\"{radius}\" length=\"{length}\"/>"),
        Geometry::Mesh { filename, scale } => {
            format!("<mesh filename=\"{filename}\" scale=\"{} {} {}\"/>", scale.x, scale.y, scale.z)
        }
    }
}

/// A checker for a probe with `a` (at `origin` in the probe link) against object `b` at `pose`.
fn probe(a: &Geometry, origin: [f64; 6], b: &Geometry, pose: DAffine3) -> CollisionChecker {
    let urdf = format!(
        r#"<robot name="probe"><link name="world"/>
        <link name="probe"><collision><origin xyz="{} {} {}" rpy="{} {} {}"/><geometry>{}</geometry></collision></link>
        <joint name="free" type="floating"><parent link="world"/><child link="probe"/></joint></robot>"#,
        origin[0],
        origin[1],
        origin[2],
        origin[3],
        origin[4],
        origin[5],
        urdf_geometry(a)
    );
    let model = Model::from_urdf_str(&urdf, &LoadOptions::default()).expect("probe URDF");
    CollisionChecker::builder(Arc::new(model))
        .environment(Environment::new().with("other", b.clone(), pose))
        .build()
        .expect("probe checker")
}

fn bx(x: f64, y: f64, z: f64) -> Geometry {
    Geometry::Box { size: DVec3::new(x, y, z) }
}

/// (in collision, distance) of the probe at `q`.
fn query(c: &CollisionChecker, q: [f64; 6]) -> (bool, f64) {
    let mut ws = c.workspace();
    let hit = c.in_collision(&q, &mut ws).unwrap();
    let d = c.min_distance(&q, &mut ws).unwrap().expect("one pair").distance;
    (hit, d)
}

#[test]
fn two_boxes_at_known_distances() {
    let c = probe(&bx(0.2, 0.2, 0.2), [0.0; 6], &bx(0.4, 0.4, 0.4), DAffine3::IDENTITY);
    // Face to face along x: 0.5 - 0.1 - 0.2.
    let cases: [([f64; 6], bool, f64); 5] = [
        ([0.5, 0.0, 0.0, 0.0, 0.0, 0.0], false, 0.2),
        ([0.0, -0.35, 0.0, 0.0, 0.0, 0.0], false, 0.05),
        // Edge to edge across the diagonal: the probe's corner region faces the box's corner.
        ([0.5, 0.5, 0.0, 0.0, 0.0, 0.0], false, (2.0f64).sqrt() * 0.2),
        // Turned 45 degrees about z, the probe's edge is 0.1 * sqrt(2) from its centre.
        ([0.5, 0.0, 0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_4], false, 0.3 - 0.1 * (2.0f64).sqrt()),
        ([0.25, 0.1, 0.0, 0.3, 0.2, 0.1], true, 0.0),
    ];
    for (q, hit, d) in cases {
        let (h, got) = query(&c, q);
        assert_eq!(h, hit, "{q:?}");
        assert!((got - d).abs() < 1e-9, "{q:?}: {got} vs {d}");
    }
}

#[test]
fn primitive_pairs_with_known_answers() {
    let sphere = Geometry::Sphere { radius: 0.1 };
    let capsule = Geometry::Capsule { radius: 0.05, length: 0.4 }; // along z, tips at +-0.25
    let cylinder = Geometry::Cylinder { radius: 0.1, length: 0.2 }; // along z
    let id = DAffine3::IDENTITY;
    let cube = bx(0.2, 0.2, 0.2);
    let cases: Vec<(&Geometry, &Geometry, [f64; 6], f64)> = vec![
        (&sphere, &sphere, [0.5, 0.0, 0.0, 0.0, 0.0, 0.0], 0.3),
        // A capsule's length is between the cap centres: its tip is at 0.2 + 0.05.
        (&sphere, &capsule, [0.0, 0.0, 0.6, 0.0, 0.0, 0.0], 0.6 - 0.1 - 0.25),
        (&sphere, &capsule, [0.3, 0.0, 0.1, 0.0, 0.0, 0.0], 0.3 - 0.1 - 0.05),
        // A cylinder along z: its flat end at z = 0.1, its side at r = 0.1.
        (&sphere, &cylinder, [0.0, 0.0, 0.5, 0.0, 0.0, 0.0], 0.3),
        (&sphere, &cylinder, [0.5, 0.0, 0.0, 0.0, 0.0, 0.0], 0.3),
        (&capsule, &capsule, [0.3, 0.0, 0.0, 0.0, 0.0, 0.0], 0.2),
        // The probe capsule lies along x (rolled about y) above the other's tip.
        (&capsule, &capsule, [0.0, 0.0, 0.5, 0.0, std::f64::consts::FRAC_PI_2, 0.0], 0.5 - 0.05 - 0.25),
        (&cube, &cylinder, [0.0, 0.0, 0.35, 0.0, 0.0, 0.0], 0.35 - 0.1 - 0.1),
        (&capsule, &cube, [0.0, 0.0, 0.5, 0.0, 0.0, 0.0], 0.5 - 0.25 - 0.1),
        (&cylinder, &cylinder, [0.0, 0.35, 0.0, 0.0, 0.0, 0.0], 0.15),
    ];
    for (a, b, q, d) in cases {
        let c = probe(a, [0.0; 6], b, id);
        let (hit, got) = query(&c, q);
        assert!(!hit && (got - d).abs() < 1e-7, "{a:?} vs {b:?} at {q:?}: {got} vs {d}");
    }
}

#[test]
fn the_margin_counts_near_misses_and_distances_stay_unpadded() {
    let sphere = Geometry::Sphere { radius: 0.1 };
    let model = probe(&sphere, [0.0; 6], &sphere, DAffine3::IDENTITY).model().clone();
    let env = Environment::new().with("other", sphere.clone(), DAffine3::IDENTITY);
    let q = [0.25, 0.0, 0.0, 0.0, 0.0, 0.0]; // 0.05 apart
    for (margin, hit) in [(0.0, false), (0.049, false), (0.051, true)] {
        let c = CollisionChecker::builder(model.clone()).environment(env.clone()).margin(margin).build().unwrap();
        let mut ws = c.workspace();
        assert_eq!(c.in_collision(&q, &mut ws).unwrap(), hit, "margin {margin}");
        assert_eq!(!c.colliding_pairs(&q, &mut ws).unwrap().is_empty(), hit);
        assert!((c.min_distance(&q, &mut ws).unwrap().unwrap().distance - 0.05).abs() < 1e-12);
    }
}

/// A small convex hull mesh (an irregular 14-vertex solid), written once.
fn hull_mesh() -> &'static Path {
    static P: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    P.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("ikseed-collision-shapes-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("hull.obj");
        let mut s = String::new();
        let pts = [
            [0.1, 0.0, 0.0],
            [-0.08, 0.01, 0.0],
            [0.0, 0.12, 0.0],
            [0.01, -0.07, 0.02],
            [0.0, 0.0, 0.15],
            [0.02, 0.0, -0.06],
            [0.05, 0.05, 0.05],
            [-0.05, -0.04, 0.06],
            [0.06, -0.05, -0.04],
            [-0.04, 0.07, -0.03],
            [0.0, 0.0, 0.0],
            [0.03, 0.02, 0.01],
            [-0.06, 0.03, 0.08],
            [0.07, 0.06, -0.02],
        ];
        for p in pts {
            s.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
        }
        s.push_str("f 1 2 3\nf 1 3 5\nf 2 4 6\n");
        std::fs::write(&path, s).unwrap();
        path
    })
}

fn geometry() -> impl Strategy<Value = Geometry> {
    let len = 0.01f64..0.4;
    prop_oneof![
        (len.clone(), len.clone(), len.clone()).prop_map(|(x, y, z)| bx(x, y, z)),
        len.clone().prop_map(|r| Geometry::Sphere { radius: 0.5 * r }),
        (len.clone(), len.clone()).prop_map(|(r, l)| Geometry::Capsule { radius: 0.5 * r, length: l }),
        (len.clone(), len.clone()).prop_map(|(r, l)| Geometry::Cylinder { radius: 0.5 * r, length: l }),
        (0.5f64..2.0, 0.5f64..2.0, 0.5f64..2.0).prop_map(|(x, y, z)| Geometry::Mesh {
            filename: hull_mesh().display().to_string(),
            scale: DVec3::new(x, y, z)
        }),
    ]
}

fn angles() -> impl Strategy<Value = [f64; 3]> {
    let a = -3.2f64..3.2;
    (a.clone(), a.clone(), a).prop_map(|(x, y, z)| [x, y, z])
}

fn point(r: f64) -> impl Strategy<Value = [f64; 3]> {
    (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| [x, y, z])
}

/// The parry shapes and world poses of the probe's shape (placed at `q`) and of the object.
fn parry_pair(
    c: &CollisionChecker,
    q: &[f64; 6],
) -> (
    (parry3d_f64::math::Pose, parry3d_f64::shape::SharedShape),
    (parry3d_f64::math::Pose, parry3d_f64::shape::SharedShape),
) {
    let mut ws = c.workspace();
    c.in_collision(q, &mut ws).unwrap();
    let (link, shape, _) = c.placed_shapes(&ws).next().expect("the probe's shape");
    let link_pose = ikseed_collision::shape::pose_from_affine(ws.link_poses().link(link));
    let (local, s1) = shape.to_parry();
    let (p2, s2) = c.object_shape(c.object_id("other").unwrap()).to_parry();
    ((link_pose * local, s1), (p2, s2))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// Two shapes whose bounding spheres are more than `gap` apart never collide, and their
    /// distance is at least `gap`.
    #[test]
    fn shapes_apart_by_more_than_their_bounding_radii_never_collide(
        a in geometry(), b in geometry(), origin_xyz in point(0.2), origin_rpy in angles(),
        rpy in angles(), pose_rpy in angles(), dir in point(1.0), gap in 0.0001f64..0.3,
    ) {
        let dir = DVec3::from_array(dir);
        prop_assume!(dir.length() > 1e-3);
        let pose = pose_from_xyz_rpy([0.3, -0.2, 0.5], pose_rpy);
        let o = [origin_xyz[0], origin_xyz[1], origin_xyz[2], origin_rpy[0], origin_rpy[1], origin_rpy[2]];
        let c = probe(&a, o, &b, pose);
        // Bounding spheres: the probe's in its link frame, the object's in the world.
        let probe_link = c.model().link_id("probe").unwrap();
        let (ca, ra) = c.link_shapes(probe_link)[0].bounding_sphere();
        let (cb, rb) = c.object_shape(c.object_id("other").unwrap()).bounding_sphere();
        let rot = rotation_from_rpy(rpy);
        // Place the probe so that its bounding-sphere centre is ra + rb + gap from the object's.
        let want_centre = cb + dir.normalize() * (ra + rb + gap);
        let t = want_centre - rot * ca;
        let q = [t.x, t.y, t.z, rpy[0], rpy[1], rpy[2]];
        let mut ws = c.workspace();
        prop_assert!(!c.in_collision(&q, &mut ws).unwrap());
        prop_assert!(c.colliding_pairs(&q, &mut ws).unwrap().is_empty());
        let d = c.min_distance(&q, &mut ws).unwrap().unwrap();
        prop_assert!(d.distance >= gap - 1e-9, "{} < {gap}", d.distance);
    }

    /// Our distance and intersection agree with parry's pairwise queries on the same shapes.
    #[test]
    fn distances_agree_with_parry(
        a in geometry(), b in geometry(), origin_xyz in point(0.2), origin_rpy in angles(),
        xyz in point(0.6), rpy in angles(), pose_rpy in angles(),
    ) {
        let o = [origin_xyz[0], origin_xyz[1], origin_xyz[2], origin_rpy[0], origin_rpy[1], origin_rpy[2]];
        let pose = pose_from_xyz_rpy([0.05, -0.02, 0.03], pose_rpy);
        let c = probe(&a, o, &b, pose);
        let q = [xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2]];
        let ((p1, s1), (p2, s2)) = parry_pair(&c, &q);
        let want = query::distance(&p1, &*s1, &p2, &*s2).unwrap().distance;
        let mut ws = c.workspace();
        let got = c.min_distance(&q, &mut ws).unwrap().unwrap();
        // parry runs GJK on a capsule as a rounded shape and stops within about 1e-5 of the
        // distance; we treat it exactly, as a segment and a radius. A cylinder is curved for both
        // (GJK stops within its relative tolerance); polytopes and spheres agree to rounding.
        let tol = if [&a, &b].iter().any(|g| matches!(g, Geometry::Capsule { .. })) {
            2e-5
        } else if [&a, &b].iter().any(|g| matches!(g, Geometry::Cylinder { .. })) {
            1e-6
        } else {
            1e-9
        };
        prop_assert!((got.distance - want).abs() <= tol * (1.0 + want), "{} vs parry {want}", got.distance);
        if want > 1e-6 {
            prop_assert!(!c.in_collision(&q, &mut ws).unwrap());
            // The closest points lie on the surfaces and are `distance` apart.
            let [x, y] = got.points.expect("apart");
            prop_assert!((x.distance(y) - got.distance).abs() < 1e-6);
        } else if want == 0.0 && query::intersection_test(&p1, &*s1, &p2, &*s2).unwrap().intersecting {
            prop_assert!(c.in_collision(&q, &mut ws).unwrap());
            prop_assert_eq!(got.distance, 0.0);
        }
    }
}

#[test]
fn parry_shapes_match_the_urdf_conventions() {
    // A URDF cylinder along z, 0.4 long: its parry twin reaches z = 0.2 and stays inside r = 0.1.
    let c = probe(&Geometry::Cylinder { radius: 0.1, length: 0.4 }, [0.0; 6], &bx(0.1, 0.1, 0.1), DAffine3::IDENTITY);
    let (pose, shape) = c.link_shapes(c.model().link_id("probe").unwrap())[0].to_parry();
    let aabb = shape.compute_aabb(&pose);
    assert!((aabb.maxs - DVec3::new(0.1, 0.1, 0.2)).length() < 1e-12, "{aabb:?}");
    // A capsule's parry twin spans its cap centres +-length/2 plus the radius.
    let c = probe(&Geometry::Capsule { radius: 0.05, length: 0.3 }, [0.0; 6], &bx(0.1, 0.1, 0.1), DAffine3::IDENTITY);
    let (pose, shape) = c.link_shapes(c.model().link_id("probe").unwrap())[0].to_parry();
    assert!((shape.compute_aabb(&pose).maxs.z - 0.2).abs() < 1e-12);
    // A rotated origin is honoured: the object box rotated 90 degrees about x swaps y and z.
    let pose = DAffine3::from_mat3_translation(
        DMat3::from_quat(DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2)),
        DVec3::ZERO,
    );
    let c = probe(&Geometry::Sphere { radius: 0.01 }, [0.0; 6], &bx(0.1, 0.2, 0.4), pose);
    // Half extents after the rotation: x 0.05, y 0.2, z 0.1.
    for (q, hit, d) in
        [([0.0, 0.25, 0.0], false, 0.04), ([0.0, 0.0, 0.15], false, 0.04), ([0.0, 0.0, 0.105], true, 0.0)]
    {
        let got = query(&c, [q[0], q[1], q[2], 0.0, 0.0, 0.0]);
        assert!(got.0 == hit && (got.1 - d).abs() < 1e-12, "{q:?}: {got:?}");
    }
    let (hit, _) = query(&c, [0.0, 0.19, 0.0, 0.0, 0.0, 0.0]);
    assert!(hit, "y extent after the rotation is 0.2");
}
