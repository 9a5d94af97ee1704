//! The search of one target's candidates for a trunk state (the step's other arms at rest):
//! streamed from the provider (scored four at a time, map samples whose goodness bound is below
//! the cutoff skipped before their wrist is solved, the complete list recorded for the cache) or
//! replayed from a cached list; the first collision-free candidate that reaches the floor ends
//! it, else the scored candidates are checked best first. And the score of a step: its targets
//! searched alone, then checked together.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicU8, Ordering};

use glam::DAffine3;
use ikseed_goodness::GoodnessWorkspace;
use ikseed_reach::{ProviderWorkspace, SampleView};

use super::StepOutcome;
use super::list_cache::CandidateList;
use super::plan::{TargetPlan, apply, row};
use super::{Scratch, SeedGenerator};
use crate::bound::{BoundPlan, BoundState, below};

/// How many candidates of a target are scored together.
pub(super) const BATCH: usize = 4;

/// How many map samples of a list have their goodness bound computed before the list may stop:
/// it goes on while at least a third of them are skipped (a bound costs about half of what a
/// skipped sample saves; runs with 8 to 32 here and a half or a third, docs/ARCHITECTURE.md).
const BOUND_TRIAL: usize = 32;

/// How many candidates of a target are tried against collisions before giving up on it.
pub(super) const MAX_COLLISION_TRIES: usize = 48;

/// The candidates a search keeps, per target (global order): their arm values row after row,
/// and `(goodness, row)` of those scored, for the best-first checks and the joint choice.
#[derive(Debug)]
pub(super) struct SearchScratch {
    pub(super) states: Vec<Vec<f64>>,
    pub(super) scored: Vec<Vec<(f64, u32)>>,
    /// Per target: the goodness of the first batch of its candidates (how many, and their
    /// values), when the step order's estimate computed them for the current gene and the
    /// target's search has not used them yet.
    pub(super) first_batch: Vec<Option<(usize, [f64; BATCH])>>,
    /// The list position of each row of a target's kept candidates.
    row_index: Vec<u32>,
    /// A candidate list being recorded while it streams from the provider.
    rec: Recording,
    pub(super) goodness: GoodnessWorkspace,
    /// The configurations of a batch of candidates being scored, and their arm values.
    pub(super) lanes: [Vec<f64>; BATCH],
    pending: Vec<f64>,
    bound: BoundState,
}

/// A candidate list being recorded ([`CandidateList`]).
#[derive(Debug, Default)]
struct Recording {
    values: Vec<f64>,
    goodness: Vec<f64>,
    /// The check outcomes (1 yes, 2 no, 0 not asked).
    accepted: Vec<u8>,
    /// The samples skipped (see [`CandidateList::skipped`]).
    skipped: Vec<(u32, u64, f64)>,
}

impl SearchScratch {
    /// Scratch space for `targets` targets, with the goodness workspace `goodness`.
    pub(super) fn new(targets: usize, goodness: GoodnessWorkspace) -> SearchScratch {
        SearchScratch {
            states: vec![Vec::new(); targets],
            scored: vec![Vec::new(); targets],
            first_batch: vec![None; targets],
            row_index: Vec::new(),
            rec: Recording::default(),
            goodness,
            lanes: std::array::from_fn(|_| Vec::new()),
            pending: Vec::new(),
            bound: BoundState::default(),
        }
    }
}

/// Sets every lane to the state `q`.
pub(super) fn fill_lanes(lanes: &mut [Vec<f64>; BATCH], q: &[f64]) {
    for lane in lanes.iter_mut() {
        lane.clear();
        lane.extend_from_slice(q);
    }
}

/// What streaming a target's candidates from the provider needs besides the visit.
struct Stream<'a> {
    query: &'a ProviderWorkspace,
    bound: Option<&'a BoundPlan>,
    /// The first batch's goodness, when the step order's estimate computed it.
    known: Option<(usize, [f64; BATCH])>,
    /// Whether the complete list is recorded for the cache.
    recording: bool,
    /// Samples whose bound is below it are skipped (in goodness, not weighted).
    cutoff: f64,
    lanes: &'a mut [Vec<f64>; BATCH],
    goodness: &'a mut GoodnessWorkspace,
    pending: &'a mut Vec<f64>,
    bound_state: &'a mut BoundState,
    values: &'a mut Vec<f64>,
    scores: &'a mut Vec<f64>,
    skipped: &'a mut Vec<(u32, u64, f64)>,
}

impl SeedGenerator {
    /// Scores seeded step `k` (its candidates already listed): the minimum over its targets of
    /// the chosen candidate's goodness. With `floor` finite, a target may stop at any
    /// collision-free candidate whose goodness reaches `floor`. `record` receives the chosen
    /// state and goodness (and makes the search exhaustive). Candidates below `cutoff` are
    /// skipped: the value is exact when it is at least `cutoff`, and below it otherwise
    /// ([`fitness_above`](Self::fitness_above)).
    pub(super) fn score_step(
        &self,
        k: usize,
        genes: &[f64],
        s: &mut Scratch,
        floor: f64,
        cutoff: f64,
        mut record: Option<&mut StepOutcome>,
    ) -> f64 {
        let plan = &self.steps[k];
        let first = plan.first;
        if !self.decode(genes, plan.index, &mut s.q) {
            return 0.0;
        }
        let floor = if record.is_some() { f64::INFINITY } else { floor };
        let mut q = std::mem::take(&mut s.q);
        let mut chosen = std::mem::take(&mut s.chosen);
        chosen.clear();
        // Each target alone (the step's other arms at rest): its best collision-free candidate.
        let mut value = f64::INFINITY;
        for (t, target) in plan.targets.iter().enumerate() {
            let at = chosen.len();
            chosen.resize(at + target.arm_vars.len(), 0.0);
            let (best, count) =
                self.search_target(first + t, target, &mut q, &mut chosen[at..], s, floor, cutoff, record.is_some());
            // Back to rest for the next target's search.
            self.rest_arm(target, &mut q);
            if let Some(r) = record.as_deref_mut() {
                r.candidates[t] = count;
                r.goodness[t] = best;
            }
            let weighted = target.weight * best;
            value = value.min(weighted);
            if best <= 0.0 || weighted < cutoff {
                break;
            }
        }
        if value > 0.0 && value >= cutoff {
            // Together: usually the choices do not collide with each other; when they do, search
            // the pairs.
            let mut at = 0;
            for target in &plan.targets {
                let width = target.arm_vars.len();
                apply(&mut q, &target.arm_vars, &chosen[at..at + width]);
                at += width;
            }
            if plan.targets.len() == 1 || self.verifier.collision_free(&q, &mut s.verify) {
                if let Some(r) = record.as_deref_mut() {
                    r.state = Some(q.clone());
                }
            } else {
                value = self.score_pairs(plan, s, &mut q, floor, cutoff, record);
            }
            if !self.robust.is_empty() && value > 0.0 {
                // The robust fitness's copies start from the chosen state.
                s.step_states[k].clone_from(&q);
            }
        }
        s.chosen = chosen;
        // Back to the rest values for the arms, ready for the next step.
        for target in &plan.targets {
            self.rest_arm(target, &mut q);
        }
        s.q = q;
        value.max(0.0)
    }

    /// Searches target `gt` alone from the state `q` (its arm at rest; left at some candidate):
    /// its best collision-free candidate's goodness (0 without one) and the number of candidates
    /// its list holds; the candidate's arm values go to `chosen`. `floor` and `cutoff` are in
    /// weighted goodness (the target's weight times its goodness). Candidates are scored in
    /// provider order; one that reaches `floor` and is free ends the search (the target cannot
    /// lower the minimum). Otherwise the scored candidates are checked best first, which usually
    /// takes one check. `outcome`: the search reports an outcome (no cache, no bound: the
    /// provider's counts).
    #[allow(clippy::too_many_arguments)]
    fn search_target(
        &self,
        gt: usize,
        target: &TargetPlan,
        q: &mut [f64],
        chosen: &mut [f64],
        s: &mut Scratch,
        floor: f64,
        cutoff: f64,
        outcome: bool,
    ) -> (f64, usize) {
        let width = target.arm_vars.len();
        let weight = target.weight;
        // The cutoff in goodness, for the bounds (which have a margin far above its rounding).
        let raw_cutoff = cutoff / weight;
        let cached = if outcome { None } else { self.replay_list(s, gt) };
        let recording = cached.is_none() && !outcome;
        // With a cutoff, the samples whose goodness bound is below it are skipped before their
        // wrist is solved: their candidates would be skipped anyway.
        let bound = target.bound.as_ref().filter(|_| cached.is_none() && !outcome && cutoff > 0.0);
        let hand = &s.listing.hands[gt];
        if let Some(b) = bound {
            b.prepare(&self.arms[target.arm].base_chain, q, hand, &mut s.search.bound);
        }
        let search = &mut s.search;
        let rec = &mut search.rec;
        rec.values.clear();
        rec.goodness.clear();
        rec.accepted.clear();
        rec.skipped.clear();
        search.row_index.clear();
        // A candidate counts when it is collision-free and the exact target is reachable from it.
        let mut check = self.verifier.alone(target.arm, gt);
        let verify = &mut s.verify;
        let rec_accepted = &mut rec.accepted;
        // The checks of candidate `i` of the list: from the replayed list's outcomes when known,
        // else computed (and kept, in the replayed list or in the recording).
        let memo = cached.as_deref().map(|l| l.accepted.as_slice());
        let mut accept_at = |q: &[f64], i: usize| -> bool {
            // A candidate replayed from a skipped sample has no slot (`i` past the list).
            let slot = memo.and_then(|m| m.get(i));
            if let Some(a) = slot {
                match a.load(Ordering::Relaxed) {
                    1 => return true,
                    2 => return false,
                    _ => {}
                }
            }
            let ok = check.accepts(q, verify);
            let code = if ok { 1 } else { 2 };
            if let Some(a) = slot {
                a.store(code, Ordering::Relaxed);
            } else if memo.is_none() && recording {
                if rec_accepted.len() <= i {
                    rec_accepted.resize(i + 1, 0);
                }
                rec_accepted[i] = code;
            }
            ok
        };
        let flat = &mut search.states[gt];
        let scored = &mut search.scored[gt];
        let row_index = &mut search.row_index;
        flat.clear();
        scored.clear();
        let mut early: Option<f64> = None;
        // The batch lanes start from this target's state (its arm's values set per candidate).
        fill_lanes(&mut search.lanes, q);
        // The trunk is walked once for the target's candidates.
        let _ = target.goodness.hold(q, &target.arm_vars, &mut search.goodness);
        let mut visit = |i: usize, values: &[f64], g: f64| {
            apply(q, &target.arm_vars, values);
            if g <= 0.0 || weight * g < cutoff {
                return ControlFlow::Continue(());
            }
            if weight * g >= floor {
                if accept_at(q, i) {
                    early = Some(g);
                    chosen.copy_from_slice(values);
                    return ControlFlow::Break(());
                }
                return ControlFlow::Continue(());
            }
            scored.push((g, (flat.len() / width) as u32));
            flat.extend_from_slice(values);
            row_index.push(i as u32);
            ControlFlow::Continue(())
        };
        let (count, complete) = match &cached {
            Some(list) => {
                let flow =
                    self.replay(list, target, hand, raw_cutoff, &mut search.lanes, &mut search.goodness, &mut visit);
                (list.goodness.len(), flow.is_continue())
            }
            None => {
                let stream = Stream {
                    query: &s.listing.queries[s.listing.query_of[gt]],
                    bound,
                    known: search.first_batch[gt].take(),
                    recording,
                    cutoff: raw_cutoff,
                    lanes: &mut search.lanes,
                    goodness: &mut search.goodness,
                    pending: &mut search.pending,
                    bound_state: &mut search.bound,
                    values: &mut rec.values,
                    scores: &mut rec.goodness,
                    skipped: &mut rec.skipped,
                };
                self.stream(target, stream, &mut visit)
            }
        };
        let best = match early {
            Some(g) => g,
            None => {
                scored.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
                let mut found = 0.0;
                for &(g, c) in scored.iter().take(MAX_COLLISION_TRIES) {
                    let values = row(flat, width, c);
                    apply(q, &target.arm_vars, values);
                    if accept_at(q, row_index[c as usize] as usize) {
                        found = g;
                        chosen.copy_from_slice(values);
                        break;
                    }
                }
                found
            }
        };
        if recording && complete {
            let mut accepted: Vec<AtomicU8> = (0..count).map(|_| AtomicU8::new(0)).collect();
            for (a, &code) in accepted.iter_mut().zip(&rec.accepted) {
                *a.get_mut() = code;
            }
            // Copies of exactly their length (the cache counts lengths); the recording buffers
            // stay, grown to the longest list so far.
            let list = CandidateList {
                hits: s.listing.hits[gt],
                values: rec.values.clone(),
                goodness: rec.goodness.clone(),
                accepted,
                skipped: rec.skipped.clone(),
            };
            self.keep_list(&s.listing.keys[gt], list);
        }
        (best, count)
    }

    /// Streams a target's candidates from the provider into `visit`, scored four at a time
    /// (`GoodnessEvaluator::evaluate_many`, the same values as one by one) and visited in
    /// provider order; a visit that ends the search leaves the rest of its batch unvisited.
    /// Returns the number of candidates the provider produced and whether the stream was
    /// complete (no visit ended it).
    fn stream(
        &self,
        target: &TargetPlan,
        st: Stream<'_>,
        visit: &mut impl FnMut(usize, &[f64], f64) -> ControlFlow<()>,
    ) -> (usize, bool) {
        let provider = &self.arms[target.arm].provider;
        let width = target.arm_vars.len();
        let Stream {
            query,
            bound,
            mut known,
            recording,
            cutoff,
            lanes,
            goodness,
            pending,
            bound_state,
            values,
            scores,
            skipped,
        } = st;
        let mut complete = true;
        let mut i = 0;
        // The first batch may have been scored already by the step order's estimate.
        let mut flush = |pending: &[f64], m: usize| -> ControlFlow<()> {
            let g = match known.take() {
                Some((km, kg)) if km == m && i == 0 => kg,
                _ => {
                    for (lane, values) in lanes.iter_mut().zip(pending.chunks_exact(width)).take(m) {
                        apply(lane, &target.arm_vars, values);
                    }
                    self.score_batch(target, lanes, m, goodness)
                }
            };
            for (row, &gl) in pending.chunks_exact(width).zip(&g).take(m) {
                if recording {
                    values.extend_from_slice(row);
                    scores.push(gl);
                }
                let flow = visit(i, row, gl);
                i += 1;
                if flow.is_break() {
                    return flow;
                }
            }
            ControlFlow::Continue(())
        };
        pending.resize(BATCH * width, 0.0);
        let mut m = 0;
        // The first batch is never skipped: it is the step order's estimate. A skipped sample is
        // recorded in its place, for replays with a lower cutoff. A list whose bounds rarely fall
        // below the cutoff (a target far above the fitness) stops computing them, which changes
        // no candidate, only the time.
        let seen = std::cell::Cell::new(0usize);
        let (mut bounded, mut skips) = (0usize, 0usize);
        let keep = |view: &SampleView<'_>| match bound {
            Some(b) if seen.get() >= BATCH && (bounded < BOUND_TRIAL || 3 * skips >= bounded) => {
                let value = b.bound(bound_state, view);
                let kept = !below(value, cutoff);
                bounded += 1;
                skips += usize::from(!kept);
                if !kept && recording {
                    skipped.push((seen.get() as u32, view.linear, value));
                }
                kept
            }
            _ => true,
        };
        let mut emit = |row: &[f64]| {
            seen.set(seen.get() + 1);
            pending[m * width..(m + 1) * width].copy_from_slice(row);
            m += 1;
            if m < BATCH {
                return ControlFlow::Continue(());
            }
            m = 0;
            let flow = flush(pending, BATCH);
            complete &= flow.is_continue();
            flow
        };
        let produced = match bound {
            Some(_) => provider.for_each_candidate_where(query, keep, &mut emit),
            None => provider.for_each_candidate(query, &mut emit),
        };
        if complete && m > 0 {
            complete &= flush(pending, m).is_continue();
        }
        (produced, complete)
    }

    /// An estimate of step `k`'s goodness for a gene whose candidates are listed: the minimum
    /// over its targets of the best weighted goodness among the first batch of candidates (taken from
    /// the list found in the cache when the candidates were listed, else computed and kept in
    /// the scratch's `first_batch` for the target's search).
    pub(super) fn first_batch_estimate(&self, k: usize, genes: &[f64], s: &mut Scratch) -> f64 {
        let plan = &self.steps[k];
        if !self.decode(genes, plan.index, &mut s.q) {
            return 0.0;
        }
        let mut value = f64::INFINITY;
        for (t, target) in plan.targets.iter().enumerate() {
            let gt = plan.first + t;
            // The list found when the candidates were listed (no second look into the shared cache).
            let values = match s.listing.lists[gt].clone() {
                Some(list) => {
                    let m = list.goodness.len().min(BATCH);
                    let mut g = [0.0; BATCH];
                    g[..m].copy_from_slice(&list.goodness[..m]);
                    (m, g)
                }
                None => {
                    let search = &mut s.search;
                    let lanes = &mut search.lanes;
                    fill_lanes(lanes, &s.q);
                    // The trunk is walked once for the target's candidates.
                    let _ = target.goodness.hold(&s.q, &target.arm_vars, &mut search.goodness);
                    let mut m = 0;
                    let query = &s.listing.queries[s.listing.query_of[gt]];
                    self.arms[target.arm].provider.for_each_candidate(query, |values| {
                        apply(&mut lanes[m], &target.arm_vars, values);
                        m += 1;
                        if m < BATCH { ControlFlow::Continue(()) } else { ControlFlow::Break(()) }
                    });
                    let g = self.score_batch(target, lanes, m, &mut search.goodness);
                    search.first_batch[gt] = Some((m, g));
                    (m, g)
                }
            };
            value = value.min(target.weight * values.1[..values.0].iter().fold(0.0, |a: f64, &b| a.max(b)));
        }
        value
    }

    /// The goodness of the first `m` lanes (as [`GoodnessEvaluator::evaluate_many`]; a
    /// configuration the measure rejects scores 0, as alone).
    ///
    /// [`GoodnessEvaluator::evaluate_many`]: ikseed_goodness::GoodnessEvaluator::evaluate_many
    pub(super) fn score_batch(
        &self,
        target: &TargetPlan,
        lanes: &[Vec<f64>; BATCH],
        m: usize,
        ws: &mut GoodnessWorkspace,
    ) -> [f64; BATCH] {
        let mut g = [0.0; BATCH];
        let refs: [&[f64]; BATCH] = std::array::from_fn(|l| lanes[l].as_slice());
        if target.goodness.evaluate_many(&refs[..m], ws, &mut g[..m]).is_err() {
            for (gl, lane) in g.iter_mut().zip(&refs[..m]) {
                *gl = target.goodness.evaluate(lane, ws).unwrap_or(0.0);
            }
        }
        g
    }

    /// Calls `visit(i, values, goodness)` for the candidates of a cached list in provider order
    /// with the candidates of its skipped samples whose bound reaches `cutoff` solved and scored
    /// in their place (`i` is `usize::MAX` for those: they have no slot in the list), until
    /// `visit` breaks. `lanes` hold the target's state. Returns `Break` when `visit` did.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn replay(
        &self,
        list: &CandidateList,
        target: &TargetPlan,
        hand: &DAffine3,
        cutoff: f64,
        lanes: &mut [Vec<f64>; BATCH],
        ws: &mut GoodnessWorkspace,
        mut visit: impl FnMut(usize, &[f64], f64) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        let width = target.arm_vars.len();
        let provider = &self.arms[target.arm].provider;
        let mut skipped = list.skipped.iter().peekable();
        let len = list.goodness.len();
        for i in 0..=len {
            while let Some(&(_, linear, bound)) = skipped.next_if(|e| e.0 as usize == i) {
                if below(bound, cutoff) {
                    continue;
                }
                // A sample has at most two candidates (the wrist's branches).
                let mut states = [[0.0; ikseed_reach::MAX_STATE]; 2];
                let mut m = 0;
                provider.for_each_candidate_of_sample(hand, linear, |values| {
                    states[m][..width].copy_from_slice(values);
                    apply(&mut lanes[m], &target.arm_vars, values);
                    m += 1;
                    if m < 2 { ControlFlow::Continue(()) } else { ControlFlow::Break(()) }
                });
                let g = self.score_batch(target, lanes, m, ws);
                for (state, &gl) in states.iter().zip(&g).take(m) {
                    visit(usize::MAX, &state[..width], gl)?;
                }
            }
            if i < len {
                visit(i, &list.values[i * width..(i + 1) * width], list.goodness[i])?;
            }
        }
        ControlFlow::Continue(())
    }
}
