//! Feasibility checks over sampled genes: [`SeedGenerator::new`] refuses a scenario with a
//! target no gene brings within reach, and [`SeedGenerator::diagnose`] says, when no gene is
//! feasible, which target is the problem and why (collisions, with their pairs, or reach).

use std::collections::HashMap;
use std::ops::ControlFlow;

use rand::{Rng, SeedableRng};

use super::plan::apply;
use super::{SeedError, SeedGenerator, TargetDiagnosis};

/// The most candidates [`SeedGenerator::diagnose`] examines per gene and target.
pub const DIAGNOSIS_CANDIDATES: usize = 64;

impl SeedGenerator {
    /// Errors when some target gets no candidate for any of a spread of genes (the corners and
    /// centre of the gene box and 512 seeded random genes): the scenario cannot be solved.
    pub(super) fn check_reachable(&self) -> Result<(), SeedError> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed);
        let n = self.genes.len();
        let mut samples: Vec<Vec<f64>> = vec![self.genes.iter().map(|g| 0.5 * (g.range.0 + g.range.1)).collect()];
        for _ in 0..512 {
            samples.push(self.genes.iter().map(|g| rng.random_range(g.range.0..=g.range.1)).collect());
        }
        if n <= 10 {
            for mask in 0..(1u32 << n) {
                samples.push(
                    self.genes
                        .iter()
                        .enumerate()
                        .map(|(i, g)| if mask >> i & 1 == 1 { g.range.1 } else { g.range.0 })
                        .collect(),
                );
            }
        }
        let mut s = self.scratch();
        for plan in &self.steps {
            for (t, target) in plan.targets.iter().enumerate() {
                let slot = &self.arms[target.arm];
                let mut reached = false;
                for genes in &samples {
                    if !self.decode(genes, plan.index, &mut s.q) {
                        continue;
                    }
                    let base = slot.base_chain.fk(&s.q);
                    let hand = base.inverse() * target.hand_world;
                    let ws = &mut s.listing.queries[plan.first + t];
                    if slot.provider.query(&hand, slot.radius, ws)? > 0
                        && slot.provider.for_each_candidate(ws, |_| ControlFlow::Break(())) > 0
                    {
                        reached = true;
                        break;
                    }
                }
                if !reached {
                    return Err(SeedError::Invalid {
                        path: self.scenario.path.clone(),
                        field: format!("step[{}].target[{t}]", plan.index),
                        message: format!(
                            "the target of arm '{}' in step '{}' is out of reach for every one of {} sampled genes (the gene ranges cannot bring it within the arm's reachability map)",
                            target.name,
                            plan.name,
                            samples.len()
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// Feasibility of each target over `samples` seeded random genes: how many genes give it any
    /// candidate, and how many a collision-free one (with the step's other arms at rest). What
    /// `ikseed seed` prints when no gene is feasible, to show which target is the problem.
    pub fn diagnose(&self, samples: usize, seed: u64) -> Vec<TargetDiagnosis> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut s = self.scratch();
        let mut out: Vec<TargetDiagnosis> = self
            .steps
            .iter()
            .flat_map(|p| {
                p.targets.iter().map(|t| TargetDiagnosis {
                    step: p.name.clone(),
                    arm: t.name.clone(),
                    samples,
                    reached: 0,
                    collision_free: 0,
                    candidates: 0,
                    colliding: 0,
                    unreachable: 0,
                    colliding_pairs: Vec::new(),
                })
            })
            .collect();
        let mut pairs: Vec<HashMap<(String, String), usize>> = vec![HashMap::new(); out.len()];
        for _ in 0..samples {
            let genes: Vec<f64> = self.genes.iter().map(|g| rng.random_range(g.range.0..=g.range.1)).collect();
            let mut g = 0;
            for plan in &self.steps {
                let ok = self.decode(&genes, plan.index, &mut s.q);
                for target in &plan.targets {
                    if ok {
                        let slot = &self.arms[target.arm];
                        let base = slot.base_chain.fk(&s.q);
                        let hand = base.inverse() * target.hand_world;
                        self.query(slot, &hand, 1.0, &mut s.listing.queries[g]);
                        let mut q = s.q.clone();
                        let mut any = false;
                        let mut free = false;
                        let mut examined = 0usize;
                        let d = &mut out[g];
                        let counts = &mut pairs[g];
                        let ws = &mut s.verify;
                        slot.provider.for_each_candidate(&s.listing.queries[g], |values| {
                            any = true;
                            examined += 1;
                            d.candidates += 1;
                            apply(&mut q, &target.arm_vars, values);
                            let clear = self.verifier.collisions(&q, ws, |a, b| {
                                *counts.entry((a.to_string(), b.to_string())).or_default() += 1;
                            });
                            if !clear {
                                d.colliding += 1;
                            }
                            free = clear && self.verifier.reaches(g, &q, ws);
                            if clear && !free {
                                d.unreachable += 1;
                            }
                            if free || examined >= DIAGNOSIS_CANDIDATES {
                                ControlFlow::Break(())
                            } else {
                                ControlFlow::Continue(())
                            }
                        });
                        out[g].reached += any as usize;
                        out[g].collision_free += free as usize;
                    }
                    g += 1;
                }
            }
        }
        for (d, counts) in out.iter_mut().zip(pairs) {
            let mut v: Vec<(String, String, usize)> = counts.into_iter().map(|((a, b), n)| (a, b, n)).collect();
            v.sort_by(|x, y| y.2.cmp(&x.2).then_with(|| (&x.0, &x.1).cmp(&(&y.0, &y.1))));
            v.truncate(5);
            d.colliding_pairs = v;
        }
        out
    }
}
