//! Kinematics layer benchmarks: tip FK, all-links FK and the world-frame Jacobian (including
//! FK) of the Panda (`panda_link0` -> `panda_link8`, the peers' chain) and of Seednoid chains.
//! Every call uses one of 1000 random in-limit configurations, cycled, as the peers do. Also the
//! Seednoid's spherical-wrist solve for random orientations, unfiltered and within the joint
//! limits (`solve_within`, which returns early for most of them).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use ikseed_benches::{criterion, panda, random_configurations, seednoid};
use ikseed_kinematics::glam::{DMat3, EulerRot};
use ikseed_kinematics::{Chain, JacobianFrame, Model, SphericalWrist, VarSubset, WristLimits};

fn chain_benches(c: &mut Criterion, label: &str, model: &Model, base: &str, tip: &str) {
    let chain = Chain::from_names(model, base, tip).expect("chain");
    let cols = VarSubset::new(model, chain.variables()).expect("columns");
    let qs = random_configurations(model, 1000, 42);
    let mut jac = vec![[0.0; 6]; cols.len()];
    let mut g = c.benchmark_group(format!("kinematics/{label}"));
    let mut i = 0;
    g.bench_function("fk_tip", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            black_box(chain.fk(black_box(&qs[i])))
        })
    });
    g.bench_function("jacobian_world", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            black_box(chain.jacobian(black_box(&qs[i]), &cols, JacobianFrame::Base, &mut jac));
            black_box(&jac);
        })
    });
    g.bench_function("jacobian_local", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            black_box(chain.jacobian(black_box(&qs[i]), &cols, JacobianFrame::Tip, &mut jac));
            black_box(&jac);
        })
    });
    g.finish();
}

fn fk_all_bench(c: &mut Criterion, label: &str, model: &Model) {
    let qs = random_configurations(model, 1000, 42);
    let mut buf = model.fk_buffer();
    let mut i = 0;
    c.bench_function(&format!("kinematics/{label}/fk_all_links"), |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            model.fk_all(black_box(&qs[i]), &mut buf);
            black_box(&buf);
        })
    });
}

/// The Seednoid's right wrist: both branches for random lower-arm and hand orientations, and
/// the same within its joint limits (most random pairs have no solution inside them).
fn wrist_benches(c: &mut Criterion, model: &Model) {
    let w = SphericalWrist::from_names(
        model,
        "r_elbow_link",
        "r_hand_link",
        ["r_wrist_y_joint", "r_wrist_r_joint", "r_hand_y_joint"],
        &[("r_wrist_p_joint", 0.0)],
    )
    .expect("the right wrist");
    let limit = |n: &str| {
        let v = model.variable(model.variable_id(n).expect("wrist joint"));
        (v.lower, v.upper)
    };
    let limits = WristLimits::new(["r_wrist_y_joint", "r_wrist_r_joint", "r_hand_y_joint"].map(limit));
    let qs = random_configurations(model, 1000, 9);
    let rot = |q: &[f64], k: usize| {
        DMat3::from_euler(EulerRot::ZYX, q[k % q.len()] * 2.0, q[(k + 1) % q.len()], q[(k + 2) % q.len()] * 2.0)
    };
    let pairs: Vec<_> = qs.iter().enumerate().map(|(k, q)| (rot(q, k), w.prepare_hand(&rot(q, k + 5)))).collect();
    let mut g = c.benchmark_group("kinematics/seednoid_wrist");
    let mut i = 0;
    g.bench_function("solve", |b| {
        b.iter(|| {
            i = (i + 1) % pairs.len();
            let (l, h) = &pairs[i];
            black_box(w.solve_prepared(black_box(l), h, 0.0))
        })
    });
    g.bench_function("solve_within", |b| {
        b.iter(|| {
            i = (i + 1) % pairs.len();
            let (l, h) = &pairs[i];
            black_box(w.solve_within(black_box(l), h, 0.0, &limits))
        })
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    let p = panda();
    chain_benches(c, "panda", &p, "panda_link0", "panda_link8");
    fk_all_bench(c, "panda", &p);
    let s = seednoid();
    chain_benches(c, "seednoid_arm", &s, "body_link", "r_hand_link");
    chain_benches(c, "seednoid_arm_waist_lifter_base", &s, "world", "r_hand_link");
    fk_all_bench(c, "seednoid", &s);
    wrist_benches(c, &s);
}

criterion_group! { name = kinematics; config = criterion(); targets = benches }
criterion_main!(kinematics);
