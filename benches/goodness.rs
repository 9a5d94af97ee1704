//! Goodness benchmarks: ns per evaluation of the paper's goodness value and of Yoshikawa's
//! manipulability, each including the Jacobian, on the chains the seed generator scores: one
//! Seednoid arm (8 joints, `body_link` -> `r_hand_link`), the arm with the waist (11 joints,
//! `world` -> `r_hand_link`), both hands at once (the minimum over two tips, 8 + 3 joints each) and
//! the Panda (7 joints). Every call uses one of 1000 random in-limit configurations, cycled.
//!
//! `paper_batch4` is the paper's goodness of four configurations at once
//! (`GoodnessEvaluator::evaluate_many`, the same values as four `evaluate` calls): compare it with
//! four times `paper`. `jacobian_only` is the Jacobian alone (the floor of every measure). `paper_of_jacobian` is the
//! Jacobian, the joint values gathered and `Measure::of_jacobian` (the crate's modified
//! Gram-Schmidt kernel, whose R factor keeps relative accuracy `eps * cond`); `paper_gram_cholesky`
//! is the same with the alternative kernel the crate does not use, the determinant of the 6 x 6
//! Gram matrix `J~ J~^T` by a hand-written Cholesky factorisation on stack arrays (relative
//! accuracy `eps * cond^2`; see the crate's README).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use ikseed_benches::{criterion, panda, random_configurations, seednoid};
use ikseed_goodness::{GoodnessEvaluator, Measure, limit_distance};
use ikseed_kinematics::{Chain, JacobianFrame, Model, VarSubset};

use ikseed_kinematics::testing::{SEEDNOID_LEFT_ARM as L_ARM, SEEDNOID_RIGHT_ARM as R_ARM};
const WAIST: [&str; 3] = ["waist_y_joint", "waist_p_joint", "waist_r_joint"];

/// The paper's goodness through the 6 x 6 Gram matrix and its Cholesky factor (n >= 6 only):
/// `f = sqrt(det(J~ J~^T)) = prod diag(L)`.
fn goodness_gram_cholesky(jac: &[[f64; 6]], q: &[f64], lower: &[f64], upper: &[f64]) -> f64 {
    let mut g = [[0.0f64; 6]; 6];
    for (i, col) in jac.iter().enumerate() {
        let d = limit_distance(q[i], lower[i], upper[i], 0.25);
        if d.is_nan() || d <= 0.0 {
            return 0.0;
        }
        let c = col.map(|x| x * d); // w = 1
        for a in 0..6 {
            for b in 0..=a {
                g[a][b] += c[a] * c[b];
            }
        }
    }
    let mut prod = 1.0;
    for j in 0..6 {
        let mut d = g[j][j];
        for k in 0..j {
            d -= g[j][k] * g[j][k];
        }
        if d.is_nan() || d <= 0.0 {
            return 0.0;
        }
        let l = d.sqrt();
        prod *= l;
        for i in j + 1..6 {
            let mut s = g[i][j];
            for k in 0..j {
                s -= g[i][k] * g[j][k];
            }
            g[i][j] = s / l;
        }
    }
    prod
}

fn chain_benches(c: &mut Criterion, label: &str, model: &Model, tips: &[(&str, &str)], joints: &[&[&str]]) {
    let chains: Vec<(Chain, VarSubset)> = tips
        .iter()
        .zip(joints)
        .map(|((base, tip), names)| {
            (Chain::from_names(model, base, tip).expect("chain"), VarSubset::from_names(model, names).expect("joints"))
        })
        .collect();
    let qs = random_configurations(model, 1000, 42);
    let mut g = c.benchmark_group(format!("goodness/{label}"));
    for (name, measure) in [
        ("paper", Measure::PAPER),
        ("yoshikawa", Measure::Yoshikawa),
        ("inverse_condition", Measure::InverseCondition),
        ("trac_ik_manip1", Measure::TracIkManip1 { k: 1.0 }),
    ] {
        let eval = GoodnessEvaluator::new(model, measure, chains.clone()).expect("evaluator");
        let mut ws = eval.workspace();
        let mut i = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 1) % qs.len();
                black_box(eval.evaluate(black_box(&qs[i]), &mut ws).expect("valid configuration"))
            })
        });
    }
    // The paper's goodness of four configurations side by side (`evaluate_many`, what the seed
    // generator calls for a target's candidates); the time is for all four.
    let eval = GoodnessEvaluator::new(model, Measure::PAPER, chains.clone()).expect("evaluator");
    let mut ws = eval.workspace();
    let mut out = [0.0; 4];
    let mut i = 0;
    g.bench_function("paper_batch4", |b| {
        b.iter(|| {
            i = (i + 4) % (qs.len() - 3);
            let batch: [&[f64]; 4] = std::array::from_fn(|l| qs[i + l].as_slice());
            eval.evaluate_many(black_box(&batch), &mut ws, &mut out).expect("valid configurations");
            black_box(out)
        })
    });
    if let [(chain, cols)] = chains.as_slice() {
        let mut jac = vec![[0.0; 6]; cols.len()];
        let mut vals = vec![0.0; cols.len()];
        let lower: Vec<f64> = cols.vars().iter().map(|v| model.variable(*v).lower).collect();
        let upper: Vec<f64> = cols.vars().iter().map(|v| model.variable(*v).upper).collect();
        let mut i = 0;
        g.bench_function("jacobian_only", |b| {
            b.iter(|| {
                i = (i + 1) % qs.len();
                black_box(chain.jacobian(black_box(&qs[i]), cols, JacobianFrame::Base, &mut jac));
                black_box(&jac);
            })
        });
        // The crate's kernel and the Gram-matrix alternative on the same footing: Jacobian, the
        // joint values gathered, then the measure.
        g.bench_function("paper_of_jacobian", |b| {
            let mut ws = ikseed_goodness::GoodnessWorkspace::new(cols.len());
            b.iter(|| {
                i = (i + 1) % qs.len();
                let q = black_box(&qs[i]);
                chain.jacobian(q, cols, JacobianFrame::Base, &mut jac);
                for (x, v) in vals.iter_mut().zip(cols.vars()) {
                    *x = q[v.index()];
                }
                black_box(Measure::PAPER.of_jacobian(&jac, &vals, &lower, &upper, &mut ws).expect("valid"))
            })
        });
        if cols.len() >= 6 {
            g.bench_function("paper_gram_cholesky", |b| {
                b.iter(|| {
                    i = (i + 1) % qs.len();
                    let q = black_box(&qs[i]);
                    chain.jacobian(q, cols, JacobianFrame::Base, &mut jac);
                    for (x, v) in vals.iter_mut().zip(cols.vars()) {
                        *x = q[v.index()];
                    }
                    black_box(goodness_gram_cholesky(&jac, &vals, &lower, &upper))
                })
            });
            // The two kernels agree (to the Gram matrix's accuracy) on these configurations.
            let eval = GoodnessEvaluator::new(model, Measure::PAPER, chains.clone()).expect("evaluator");
            let mut ws = eval.workspace();
            for q in &qs {
                chain.jacobian(q, cols, JacobianFrame::Base, &mut jac);
                for (x, v) in vals.iter_mut().zip(cols.vars()) {
                    *x = q[v.index()];
                }
                let (a, b) =
                    (eval.evaluate(q, &mut ws).expect("valid"), goodness_gram_cholesky(&jac, &vals, &lower, &upper));
                assert!((a - b).abs() <= 1e-6 * a.abs().max(1e-300) || (a - b).abs() < 1e-18, "{label}: {a} vs {b}");
            }
        }
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    let s = seednoid();
    let arm_waist: Vec<&str> = R_ARM.iter().chain(&WAIST).copied().collect();
    let left_waist: Vec<&str> = L_ARM.iter().chain(&WAIST).copied().collect();
    chain_benches(c, "seednoid_arm8", &s, &[("body_link", "r_hand_link")], &[&R_ARM]);
    chain_benches(c, "seednoid_arm8_waist3", &s, &[("world", "r_hand_link")], &[&arm_waist]);
    chain_benches(
        c,
        "seednoid_two_hands_min",
        &s,
        &[("world", "r_hand_link"), ("world", "l_hand_link")],
        &[&arm_waist, &left_waist],
    );
    let p = panda();
    let names: Vec<String> = (1..=7).map(|i| format!("panda_joint{i}")).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    chain_benches(c, "panda7", &p, &[("panda_link0", "panda_link8")], &[&names]);
}

criterion_group! {
    name = goodness;
    config = criterion();
    targets = benches
}
criterion_main!(goodness);
