//! Collision layer benchmarks, in ns per query over 1000 seeded random in-limit states, cycled:
//!
//! - the bundled Seednoid (primitive shapes) with its automatic allowed-collision matrix, self
//!   collision only and with a table (a 1.2 x 0.8 m top, 0.04 m thick, its surface 0.7 m high,
//!   its front edge 0.30 m in front of `base_link`), for `in_collision` and `min_distance`;
//!   states are "mixed" (uniform inside the limits: arms, waist, lifter, neck; base and fingers at
//!   0) and "free" (the collision-free ones among them);
//! - a robot with mesh collision shapes, the Panda: example-robot-data's `panda.urdf` with its
//!   collision STL meshes and its SRDF when the wheel is installed (the peers' venv, or the
//!   folder in `IKSEED_PANDA_DESCRIPTION`), otherwise the bundled Panda with every primitive
//!   replaced by a generated mesh of it (written to a temporary folder). Which one ran is printed.
//!   With example-robot-data, the states are those of the coal peer script
//!   (`crates/ikseed-collision/peers/pinocchio_collision.py`, in `$PEERS_OUT` or /tmp/peers/out)
//!   when it has run, so that both libraries are timed on the same 1000 states.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use ikseed_benches::{criterion, data_dir, random_configurations};
use ikseed_collision::{
    AcmOptions, AllowedCollisionMatrix, CollisionChecker, CollisionWorkspace, Environment, MeshLoader, generate_acm,
};
use ikseed_kinematics::glam::{DAffine3, DVec3};
use ikseed_kinematics::{Geometry, LoadOptions, Model};

/// The table of the benchmarks and tests: top 1.2 x 0.8 x 0.04 m, surface at 0.7 m.
fn table() -> Environment {
    let mut env = Environment::new();
    env.add_box("table", DVec3::new(0.8, 1.2, 0.04), DAffine3::from_translation(DVec3::new(0.70, 0.0, 0.68)));
    env
}

/// Uniform states for the Seednoid's upper body and lifter; the base and the fingers stay at 0.
fn seednoid_states(model: &Model, n: usize) -> Vec<Vec<f64>> {
    let fixed: Vec<usize> = model
        .variables()
        .iter()
        .enumerate()
        .filter(|(_, v)| v.name.starts_with("base_") || ["thumb", "index"].iter().any(|f| v.name.contains(f)))
        .map(|(i, _)| i)
        .collect();
    let mut qs = random_configurations(model, n, 7);
    for q in &mut qs {
        for &i in &fixed {
            q[i] = 0.0;
        }
    }
    qs
}

fn free_states(checker: &CollisionChecker, qs: &[Vec<f64>], n: usize) -> Vec<Vec<f64>> {
    let mut ws = checker.workspace();
    let free: Vec<Vec<f64>> =
        qs.iter().filter(|q| !checker.in_collision(q, &mut ws).expect("valid state")).take(n).cloned().collect();
    assert!(free.len() >= qs.len().min(n) / 4, "too few collision-free states ({})", free.len());
    free
}

fn fraction_free(checker: &CollisionChecker, qs: &[Vec<f64>]) -> f64 {
    let mut ws = checker.workspace();
    qs.iter().filter(|q| !checker.in_collision(q, &mut ws).expect("valid state")).count() as f64 / qs.len() as f64
}

fn query_benches(c: &mut Criterion, group: &str, checker: &CollisionChecker, sets: &[(&str, &[Vec<f64>])]) {
    let mut ws: CollisionWorkspace = checker.workspace();
    let mut g = c.benchmark_group(group);
    for (label, qs) in sets {
        eprintln!("{group}/{label}: {} states, {:.0}% collision-free", qs.len(), 100.0 * fraction_free(checker, qs));
        let mut i = 0;
        g.bench_function(format!("in_collision/{label}"), |b| {
            b.iter(|| {
                i = (i + 1) % qs.len();
                black_box(checker.in_collision(black_box(&qs[i]), &mut ws).expect("valid state"))
            })
        });
        g.bench_function(format!("min_distance/{label}"), |b| {
            b.iter(|| {
                i = (i + 1) % qs.len();
                black_box(checker.min_distance(black_box(&qs[i]), &mut ws).expect("valid state"))
            })
        });
    }
    g.finish();
}

fn seednoid_benches(c: &mut Criterion) {
    let model = Arc::new(
        Model::from_urdf_file(data_dir().join("robots/seednoid/seednoid.urdf"), &LoadOptions::default())
            .expect("Seednoid"),
    );
    let robot = CollisionChecker::builder(model.clone()).build().expect("Seednoid shapes");
    let acm = generate_acm(&robot, &AcmOptions { samples: 100_000, seed: 0, ..AcmOptions::default() }, &|_| {})
        .expect("matrix")
        .matrix;
    let selfc = CollisionChecker::builder(model.clone()).allowed(acm.clone()).build().expect("checker");
    let tablec = CollisionChecker::builder(model.clone()).allowed(acm).environment(table()).build().expect("checker");
    eprintln!(
        "seednoid: {} checked link pairs ({} shape pairs) after the automatic matrix",
        selfc.checked_link_pairs().len(),
        selfc.num_shape_pairs()
    );
    let mixed = seednoid_states(&model, 1000);
    let free_self = free_states(&selfc, &seednoid_states(&model, 4000), 1000);
    let free_table = free_states(&tablec, &seednoid_states(&model, 4000), 1000);
    query_benches(c, "collision/seednoid_self", &selfc, &[("mixed", &mixed), ("free", &free_self)]);
    query_benches(c, "collision/seednoid_self_table", &tablec, &[("mixed", &mixed), ("free", &free_table)]);
}

/// example-robot-data's Panda description folder, if installed.
fn panda_description() -> Option<PathBuf> {
    let dir = match std::env::var_os("IKSEED_PANDA_DESCRIPTION") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(
            "/tmp/peers/venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/panda_description",
        ),
    };
    dir.join("urdf/panda.urdf").is_file().then_some(dir)
}

/// Writes an OBJ file with `points` as vertices (the hull is all that matters) and no faces.
fn write_point_obj(path: &Path, points: &[DVec3]) {
    let mut s = String::new();
    for p in points {
        s.push_str(&format!("v {} {} {}\n", p.x, p.y, p.z));
    }
    // One fan of faces so that every reader sees a mesh; the hull uses all vertices anyway.
    for i in 2..points.len() {
        s.push_str(&format!("f 1 {} {}\n", i, i + 1));
    }
    std::fs::write(path, s).expect("write mesh");
}

/// Surface points of a primitive (48 around each circle, 8 circles along an axis).
fn primitive_points(g: &Geometry) -> Vec<DVec3> {
    let ring = |r: f64, z: f64| {
        (0..48).map(move |k| {
            let a = k as f64 * std::f64::consts::TAU / 48.0;
            DVec3::new(r * a.cos(), r * a.sin(), z)
        })
    };
    match g {
        Geometry::Box { size } => (0..8)
            .map(|i| DVec3::new((i & 1) as f64 - 0.5, ((i >> 1) & 1) as f64 - 0.5, ((i >> 2) & 1) as f64 - 0.5) * *size)
            .collect(),
        Geometry::Cylinder { radius, length } => {
            ring(*radius, -0.5 * length).chain(ring(*radius, 0.5 * length)).collect()
        }
        Geometry::Sphere { radius } | Geometry::Capsule { radius, .. } => {
            let half = if let Geometry::Capsule { length, .. } = g { 0.5 * length } else { 0.0 };
            (0..=8)
                .flat_map(|j| {
                    let t = -std::f64::consts::FRAC_PI_2 + j as f64 * std::f64::consts::PI / 8.0;
                    let shift = if t < 0.0 { -half } else { half };
                    ring(radius * t.cos(), radius * t.sin() + shift).collect::<Vec<_>>()
                })
                .collect()
        }
        Geometry::Mesh { .. } => unreachable!("the bundled Panda has no meshes"),
    }
}

/// The bundled Panda with each primitive replaced by a generated mesh (in `dir`).
fn generated_mesh_panda(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(data_dir().join("robots/panda/panda.urdf")).expect("panda.urdf");
    let model = Model::from_urdf_str(&text, &LoadOptions::default()).expect("Panda");
    let shapes: Vec<&Geometry> = model.links().iter().flat_map(|l| l.collisions.iter().map(|s| &s.geometry)).collect();
    let mut out = String::new();
    let mut rest = text.as_str();
    for (k, g) in shapes.iter().enumerate() {
        let start = rest.find("<geometry>").expect("a geometry per shape");
        let end = rest[start..].find("</geometry>").expect("closed geometry") + start + "</geometry>".len();
        let file = format!("shape{k}.obj");
        write_point_obj(&dir.join(&file), &primitive_points(g));
        out.push_str(&rest[..start]);
        out.push_str(&format!("<geometry><mesh filename=\"{file}\"/></geometry>"));
        rest = &rest[end..];
    }
    out.push_str(rest);
    let path = dir.join("panda_meshes.urdf");
    std::fs::write(&path, out).expect("write URDF");
    path
}

fn panda_benches(c: &mut Criterion) {
    let tmp = std::env::temp_dir().join(format!("ikseed-collision-bench-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).expect("temporary folder");
    let (label, urdf, srdf) = match panda_description() {
        Some(dir) => {
            eprintln!("panda: example-robot-data's panda.urdf, collision STL meshes and SRDF from {}", dir.display());
            ("panda_erd_meshes", dir.join("urdf/panda.urdf"), Some(dir.join("srdf/panda.srdf")))
        }
        None => {
            eprintln!("panda: example-robot-data not found; the bundled Panda with generated OBJ meshes");
            ("panda_generated_meshes", generated_mesh_panda(&tmp), None)
        }
    };
    let model = Arc::new(Model::from_urdf_file(&urdf, &LoadOptions::default()).expect("Panda URDF"));
    let acm = match &srdf {
        Some(p) => AllowedCollisionMatrix::from_srdf_file(p, &model).expect("Panda SRDF"),
        None => {
            let robot = CollisionChecker::builder(model.clone()).build().expect("Panda shapes");
            generate_acm(&robot, &AcmOptions::default(), &|_| {}).expect("matrix").matrix
        }
    };
    let checker = CollisionChecker::builder(model.clone())
        .mesh_loader(MeshLoader::new())
        .allowed(acm)
        .build()
        .expect("Panda checker");
    let hull_vertices: usize = model
        .links()
        .iter()
        .filter_map(|l| model.link_id(&l.name).ok())
        .flat_map(|l| checker.link_shapes(l).iter().filter_map(|s| s.hull_vertices()))
        .sum();
    eprintln!(
        "panda: {} checked link pairs, {} hull vertices in all",
        checker.checked_link_pairs().len(),
        hull_vertices
    );
    // The peer's states when its script has run (the same 1000 states coal was timed on).
    let peer_states = std::env::var_os("PEERS_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/tmp/peers/out"))
        .join("panda_collision_states.csv");
    let mixed = match (srdf.is_some(), read_states(&model, &peer_states)) {
        (true, Some(qs)) => {
            eprintln!("panda: the states of {}", peer_states.display());
            qs
        }
        _ => random_configurations(&model, 1000, 7),
    };
    let free = free_states(&checker, &mixed, 1000);
    query_benches(c, &format!("collision/{label}"), &checker, &[("mixed", &mixed), ("free", &free)]);
    let _ = std::fs::remove_dir_all(&tmp);
}

/// Rows of a joints CSV (a header of variable names), or `None` if the file is absent.
fn read_states(model: &Model, path: &Path) -> Option<Vec<Vec<f64>>> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let vars: Vec<usize> = lines
        .next()?
        .split(',')
        .map(|n| model.variable_id(n.trim()).map(|v| v.index()))
        .collect::<Result<_, _>>()
        .ok()?;
    let mut out = Vec::new();
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let mut q = model.zero_configuration();
        for (v, x) in vars.iter().zip(line.split(',')) {
            q[*v] = x.trim().parse().ok()?;
        }
        out.push(q);
    }
    Some(out)
}

fn benches(c: &mut Criterion) {
    seednoid_benches(c);
    panda_benches(c);
}

criterion_group! { name = collision; config = criterion(); targets = benches }
criterion_main!(collision);
