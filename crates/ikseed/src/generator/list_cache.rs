//! The candidate-list cache: the complete candidate list of a target for a trunk state (its arm
//! values, goodness, check outcomes and the samples its search skipped), kept for the GA's
//! children that repeat a parent's trunk state and for hands that hold still. Replaying a list
//! gives the same decisions, to the bit, as computing it again.

use std::collections::{HashMap, VecDeque};
use std::sync::Arc;
use std::sync::atomic::AtomicU8;

use super::{Scratch, SeedGenerator};

/// The default memory of the candidate-list cache, in MiB.
pub(super) const LIST_CACHE_MIB: usize = 32;

/// The complete candidate list of one target for one trunk state, in provider order: each
/// candidate's arm values and goodness. It is a pure function of its key, so replaying it gives
/// the same decisions, to the bit, as streaming the provider and computing the goodness again.
#[derive(Debug)]
pub(super) struct CandidateList {
    /// The map samples the query found.
    pub(super) hits: usize,
    /// Row after row, `width` values per candidate.
    pub(super) values: Vec<f64>,
    pub(super) goodness: Vec<f64>,
    /// Per candidate, whether it passed the collision and reach checks, once some search asked:
    /// 0 not yet, 1 yes, 2 no. The checks are pure functions of the key and the candidate (the
    /// other arms are at rest), so any thread may fill them in.
    pub(super) accepted: Vec<AtomicU8>,
    /// The map samples the recording search skipped, their goodness bound below its cutoff
    /// (never in the first batch): `(position, linear index, bound)`, the position being the
    /// number of candidates before the sample's. A replay with a lower cutoff solves those
    /// whose bound reaches it, in their place, so any search may replay any list.
    pub(super) skipped: Vec<(u32, u64, f64)>,
}

/// The candidate lists computed recently, shared by the threads, oldest evicted first. GA
/// children often repeat a parent's trunk state for some steps (a quarter of the front-grasp step
/// evaluations), and a hand that holds still over several steps repeats its list within a gene.
#[derive(Debug, Default)]
pub(super) struct ListCache {
    map: HashMap<Vec<u64>, Arc<CandidateList>>,
    order: VecDeque<Vec<u64>>,
    /// The `f64`s stored, and the most it may store.
    stored: usize,
    capacity: usize,
}

impl CandidateList {
    /// Its size in `f64`s (the check outcomes rounded up to whole `f64`s).
    fn size(&self) -> usize {
        self.values.len() + self.goodness.len() + self.accepted.len().div_ceil(8) + 3 * self.skipped.len()
    }
}

impl ListCache {
    /// An empty cache of at most `mib` MiB.
    pub(super) fn with_mib(mib: usize) -> ListCache {
        ListCache { capacity: mib.saturating_mul(1 << 17), ..ListCache::default() }
    }

    pub(super) fn get(&self, key: &[u64]) -> Option<Arc<CandidateList>> {
        self.map.get(key).cloned()
    }

    pub(super) fn insert(&mut self, key: &[u64], list: CandidateList) {
        if self.map.contains_key(key) {
            return;
        }
        let size = list.size();
        if size > self.capacity {
            return;
        }
        while self.stored + size > self.capacity {
            let Some(old) = self.order.pop_front() else { return };
            if let Some(l) = self.map.remove(&old) {
                self.stored -= l.size();
            }
        }
        self.stored += size;
        self.order.push_back(key.to_vec());
        self.map.insert(key.to_vec(), Arc::new(list));
    }
}

impl SeedGenerator {
    /// The cached candidate list with this key, if any.
    pub(super) fn cached_list(&self, key: &[u64]) -> Option<Arc<CandidateList>> {
        self.lists.lock().unwrap_or_else(std::sync::PoisonError::into_inner).get(key)
    }

    /// The candidate list of target `g` to replay, if there is one: found when its candidates
    /// were listed, or cached since (by another target of this gene or another thread).
    pub(super) fn replay_list(&self, s: &Scratch, g: usize) -> Option<Arc<CandidateList>> {
        s.listing.lists[g].clone().or_else(|| self.cached_list(&s.listing.keys[g]))
    }

    /// Keeps a complete list in the cache (evicting the oldest when full).
    pub(super) fn keep_list(&self, key: &[u64], list: CandidateList) {
        self.lists.lock().unwrap_or_else(std::sync::PoisonError::into_inner).insert(key, list);
    }
}
