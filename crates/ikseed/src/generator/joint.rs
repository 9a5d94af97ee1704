//! The joint choice of a multi-target step (two hands) whose individually best candidates collide
//! with each other: every candidate of every target scored, then one chosen per target — for two
//! targets by a branch and bound over both lists, for more greedily.

use std::ops::ControlFlow;

use super::StepOutcome;
use super::plan::{StepPlan, apply, row};
use super::search::{MAX_COLLISION_TRIES, fill_lanes};
use super::{Scratch, SeedGenerator};

impl SeedGenerator {
    /// The exhaustive joint choice of a multi-target step whose individually best candidates
    /// collide with each other: every candidate of every target scored, then
    /// [`choose_jointly`](Self::choose_jointly). Candidates below `cutoff` are left out: the
    /// lists keep the order of the exhaustive ones, only shorter, so a choice at or above
    /// `cutoff` is the same.
    pub(super) fn score_pairs(
        &self,
        plan: &StepPlan,
        s: &mut Scratch,
        q: &mut [f64],
        floor: f64,
        cutoff: f64,
        mut record: Option<&mut StepOutcome>,
    ) -> f64 {
        for (t, target) in plan.targets.iter().enumerate() {
            let gt = plan.first + t;
            let cached = if record.is_none() { self.replay_list(s, gt) } else { None };
            let provider = &self.arms[target.arm].provider;
            let search = &mut s.search;
            let flat = &mut search.states[gt];
            flat.clear();
            let width = target.arm_vars.len();
            let scored = &mut search.scored[gt];
            scored.clear();
            // The trunk is walked once for the target's candidates.
            let _ = target.goodness.hold(q, &target.arm_vars, &mut search.goodness);
            let weight = target.weight;
            if let Some(list) = cached {
                // The same candidates in the same order, with their goodness (those of skipped
                // samples solved again where their bound reaches the cutoff).
                fill_lanes(&mut search.lanes, q);
                let hand = &s.listing.hands[gt];
                let _ = self.replay(
                    &list,
                    target,
                    hand,
                    cutoff / weight,
                    &mut search.lanes,
                    &mut search.goodness,
                    |_, values, g| {
                        if g > 0.0 && weight * g >= cutoff {
                            scored.push((g, (flat.len() / width) as u32));
                        }
                        flat.extend_from_slice(values);
                        ControlFlow::Continue(())
                    },
                );
            } else {
                provider.for_each_candidate(&s.listing.queries[s.listing.query_of[gt]], |values| {
                    flat.extend_from_slice(values);
                    ControlFlow::Continue(())
                });
                for (c, values) in flat.chunks_exact(width).enumerate() {
                    apply(q, &target.arm_vars, values);
                    let g = target.goodness.evaluate(q, &mut search.goodness).unwrap_or(0.0);
                    if g > 0.0 && weight * g >= cutoff {
                        scored.push((g, c as u32));
                    }
                }
            }
            if scored.is_empty() {
                return 0.0;
            }
            scored.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        }
        if let Some(r) = record.as_deref_mut() {
            r.goodness.iter_mut().for_each(|g| *g = 0.0);
        }
        self.choose_jointly(plan, s, q, floor, record)
    }

    /// Chooses one scored candidate per target of a multi-target step: without collisions the
    /// best of each; with collisions, for two targets a branch and bound over both lists (best
    /// first, at most [`MAX_COLLISION_TRIES`] each), for more the best free one of each target
    /// given the choices before it.
    fn choose_jointly(
        &self,
        plan: &StepPlan,
        s: &mut Scratch,
        q: &mut [f64],
        floor: f64,
        record: Option<&mut StepOutcome>,
    ) -> f64 {
        let n = plan.targets.len();
        let first = plan.first;
        let v = &self.verifier;
        let (search, ws) = (&s.search, &mut s.verify);
        let mut chosen: Vec<(f64, u32)> = Vec::with_capacity(n);
        // Weighted goodness: the target's weight times its goodness (the lists' order is the
        // same in both).
        let weighted = |t: usize, g: f64| plan.targets[t].weight * g;
        let value = if v.checker().is_none() {
            chosen.extend((0..n).map(|t| search.scored[first + t][0]));
            chosen.iter().enumerate().map(|(t, x)| weighted(t, x.0)).fold(f64::INFINITY, f64::min)
        } else if n == 2 {
            let (ta, tb) = (&plan.targets[0], &plan.targets[1]);
            let mut best = 0.0;
            let mut pair: Option<((f64, u32), (f64, u32))> = None;
            'outer: for &(ga, ca) in search.scored[first].iter().take(MAX_COLLISION_TRIES) {
                if weighted(0, ga) <= best {
                    break;
                }
                apply(q, &ta.arm_vars, row(&search.states[first], ta.arm_vars.len(), ca));
                for &(gb, cb) in search.scored[first + 1].iter().take(MAX_COLLISION_TRIES) {
                    if weighted(1, gb) <= best {
                        break;
                    }
                    apply(q, &tb.arm_vars, row(&search.states[first + 1], tb.arm_vars.len(), cb));
                    if v.collision_free(q, ws) && v.reaches(first, q, ws) && v.reaches(first + 1, q, ws) {
                        best = weighted(0, ga).min(weighted(1, gb));
                        pair = Some(((ga, ca), (gb, cb)));
                        if best >= floor {
                            break 'outer;
                        }
                        break;
                    }
                }
            }
            if let Some((a, b)) = pair {
                chosen.push(a);
                chosen.push(b);
            }
            best
        } else {
            let mut value = f64::INFINITY;
            for (t, target) in plan.targets.iter().enumerate() {
                let found = search.scored[first + t].iter().take(MAX_COLLISION_TRIES).find(|&&(_, c)| {
                    apply(q, &target.arm_vars, row(&search.states[first + t], target.arm_vars.len(), c));
                    v.accepts(first + t, q, ws)
                });
                match found {
                    Some(&x) => {
                        value = value.min(weighted(t, x.0));
                        chosen.push(x);
                    }
                    None => {
                        value = 0.0;
                        chosen.clear();
                        break;
                    }
                }
            }
            value
        };
        if chosen.len() == n {
            // The chosen state (for the outcome, and for the robust fitness's copies).
            for (t, (target, &(_, c))) in plan.targets.iter().zip(&chosen).enumerate() {
                apply(q, &target.arm_vars, row(&search.states[first + t], target.arm_vars.len(), c));
            }
            if let Some(r) = record {
                for (g, &(x, _)) in r.goodness.iter_mut().zip(&chosen) {
                    *g = x;
                }
                r.state = Some(q.to_vec());
            }
        }
        value
    }
}
