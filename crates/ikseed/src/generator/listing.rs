//! Listing a gene's candidates: every target's hand pose brought into its arm's base frame and
//! the map queried near the wrist centre it demands (the wrists are solved later, lazily, by the
//! search), a target's query shared with an earlier target of the same arm and pose, or its
//! whole candidate list taken from the cache.

use std::sync::Arc;

use glam::DAffine3;
use ikseed_reach::ProviderWorkspace;

use super::list_cache::CandidateList;
use super::plan::ArmSlot;
use super::{Scratch, SeedGenerator};

/// Per target (global order): its query and what it found.
#[derive(Debug)]
pub(super) struct ListingScratch {
    /// The provider's query of every target of every seeded step.
    pub(super) queries: Vec<ProviderWorkspace>,
    /// The map samples each target's last query found.
    pub(super) hits: Vec<usize>,
    /// The hand pose in its arm's base frame, and the target whose query it shares (itself, or an
    /// earlier target of the same arm with the same pose bit for bit, such as a hand that holds
    /// still while the other one moves).
    pub(super) hands: Vec<DAffine3>,
    pub(super) query_of: Vec<usize>,
    /// The key of its candidate list (class, trunk state and hand pose bits), and the list when it
    /// was found in the generator's cache (no query was made then).
    pub(super) keys: Vec<Vec<u64>>,
    pub(super) lists: Vec<Option<Arc<CandidateList>>>,
}

impl ListingScratch {
    /// Scratch space for `targets` targets.
    pub(super) fn new(targets: usize) -> ListingScratch {
        ListingScratch {
            queries: (0..targets).map(|_| ProviderWorkspace::new()).collect(),
            hits: vec![0; targets],
            hands: vec![DAffine3::IDENTITY; targets],
            query_of: (0..targets).collect(),
            keys: vec![Vec::new(); targets],
            lists: vec![None; targets],
        }
    }
}

impl SeedGenerator {
    /// The number of map samples near the wrist centre of `hand` (in the arm's base frame),
    /// within `share` of the arm's radius (an arm the coarse search leaves alone, at its
    /// radius). A map error counts as none and is kept for [`take_map_error`](Self::take_map_error).
    pub(super) fn query(&self, slot: &ArmSlot, hand: &DAffine3, share: f64, ws: &mut ProviderWorkspace) -> usize {
        let radius = if slot.coarse { share * slot.radius } else { slot.radius };
        slot.provider.query(hand, radius, ws).unwrap_or_else(|e| {
            self.map_error.lock().unwrap_or_else(std::sync::PoisonError::into_inner).get_or_insert(e);
            0
        })
    }

    /// Queries the map of every target for a gene. Returns the number of targets with no map
    /// sample near their wrist centre (all the targets of a step whose lifter coupling fails
    /// count). With `use_cache`, a target whose candidate list is in the generator's cache takes
    /// it instead of a query. With `stop_unreached`, it returns 1 at the first unreached target
    /// (the caller only needs to know there is one).
    pub(super) fn list_candidates(
        &self,
        genes: &[f64],
        s: &mut Scratch,
        use_cache: bool,
        stop_unreached: bool,
    ) -> usize {
        let mut g = 0;
        let mut unreached = 0;
        let l = &mut s.listing;
        for plan in &self.steps {
            let ok = self.decode(genes, plan.index, &mut s.q);
            for target in &plan.targets {
                l.query_of[g] = g;
                l.lists[g] = None;
                s.search.first_batch[g] = None;
                let n = if ok {
                    let slot = &self.arms[target.arm];
                    let base = slot.base_chain.fk(&s.q);
                    let hand = base.inverse() * target.hand_world;
                    l.hands[g] = hand;
                    let bits = |a: &DAffine3| a.to_cols_array().map(f64::to_bits);
                    // The list's key: its class, the radius share, the trunk state (the arms at
                    // rest) and the hand.
                    let key = &mut l.keys[g];
                    key.clear();
                    key.push(target.list_class as u64);
                    key.push(s.radius_share.to_bits());
                    key.extend(s.q.iter().map(|x| x.to_bits()));
                    key.extend(bits(&hand));
                    if use_cache {
                        l.lists[g] = self.cached_list(&l.keys[g]);
                    }
                    let same = (0..g).find(|&e| {
                        l.query_of[e] == e
                            && l.hits[e] > 0
                            && l.lists[e].is_none()
                            && self.target(e).arm == target.arm
                            && bits(&l.hands[e]) == bits(&hand)
                    });
                    match (&l.lists[g], same) {
                        (Some(list), _) => list.hits,
                        (None, Some(e)) => {
                            l.query_of[g] = e;
                            l.hits[e]
                        }
                        (None, None) => self.query(slot, &hand, s.radius_share, &mut l.queries[g]),
                    }
                } else {
                    0
                };
                l.hits[g] = n;
                unreached += (n == 0) as usize;
                if stop_unreached && n == 0 {
                    return unreached;
                }
                g += 1;
            }
        }
        unreached
    }
}
