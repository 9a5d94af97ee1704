//! The genetic operators: fitness ordering, parent selection, crossover and mutation.
//!
//! Every operator draws from the random number generator it is given, on the calling thread, in
//! a fixed order, and writes into buffers it is given: none allocates.

use std::cmp::Ordering;

use rand::Rng;

use crate::config::{Crossover, Mutation, Selection};

/// Orders two fitness values, `Greater` meaning that `a` is better; NaN is worse than anything,
/// and two NaN are equal.
pub(crate) fn fitness_cmp(a: f64, b: f64) -> Ordering {
    match (a.is_nan(), b.is_nan()) {
        (true, true) => Ordering::Equal,
        (true, false) => Ordering::Less,
        (false, true) => Ordering::Greater,
        (false, false) => a.total_cmp(&b),
    }
}

/// Tells whether fitness `a` is strictly better than fitness `b` (NaN counts as worst).
pub(crate) fn is_better(a: f64, b: f64) -> bool {
    fitness_cmp(a, b) == Ordering::Greater
}

/// Sorts the indices `order` of the population best first by `fitness`, ties by index.
///
/// The order is total, so the result does not depend on the sorting algorithm.
pub(crate) fn sort_best_first(order: &mut [usize], fitness: &[f64]) {
    order.sort_unstable_by(|&i, &j| fitness_cmp(fitness[j], fitness[i]).then(i.cmp(&j)));
}

/// Draws a value uniformly in `[lo, hi]` (`lo <= hi`, both finite).
pub(crate) fn uniform<R: Rng + ?Sized>(rng: &mut R, lo: f64, hi: f64) -> f64 {
    let u: f64 = rng.random();
    (lo + (hi - lo) * u).clamp(lo, hi)
}

/// Draws a standard normal value (Box–Muller, one draw of two uniforms per value).
pub(crate) fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    // `1 - u` is in (0, 1], so the logarithm is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Fills `parents` with the population indices of the selected parents.
///
/// `order` is the population sorted best first and `rank[i]` is the position of individual `i`
/// in `order`.
pub(crate) fn select<R: Rng + ?Sized>(
    selection: Selection,
    order: &[usize],
    rank: &[usize],
    rng: &mut R,
    parents: &mut [usize],
) {
    let population = order.len();
    match selection {
        Selection::SteadyState => parents.copy_from_slice(&order[..parents.len()]),
        Selection::Tournament { size } => {
            for parent in parents.iter_mut() {
                let mut winner = rng.random_range(0..population);
                for _ in 1..size {
                    let contestant = rng.random_range(0..population);
                    if rank[contestant] < rank[winner] {
                        winner = contestant;
                    }
                }
                *parent = winner;
            }
        }
        Selection::Rank => {
            // Position `p` (0 = best) weighs `population - p`; the weights sum to n(n+1)/2.
            let n = population as u128;
            let total = n * (n + 1) / 2;
            for parent in parents.iter_mut() {
                let mut ticket = rng.random_range(0..total);
                let mut position = 0;
                loop {
                    let weight = (population - position) as u128;
                    if ticket < weight || position + 1 == population {
                        break;
                    }
                    ticket -= weight;
                    position += 1;
                }
                *parent = order[position];
            }
        }
    }
}

/// Writes into `child` the crossover of parents `p1` and `p2`, within `bounds`.
pub(crate) fn crossover<R: Rng + ?Sized>(
    crossover: Crossover,
    p1: &[f64],
    p2: &[f64],
    bounds: &[(f64, f64)],
    rng: &mut R,
    child: &mut [f64],
) {
    match crossover {
        Crossover::SinglePoint => {
            let point = rng.random_range(0..child.len());
            child[..point].copy_from_slice(&p1[..point]);
            child[point..].copy_from_slice(&p2[point..]);
        }
        Crossover::Uniform => {
            for ((c, &a), &b) in child.iter_mut().zip(p1).zip(p2) {
                *c = if rng.random::<bool>() { b } else { a };
            }
        }
        Crossover::Blend { alpha } => {
            for (g, c) in child.iter_mut().enumerate() {
                let (lo, hi) = bounds[g];
                let (y1, y2) = min_max(p1[g], p2[g]);
                let extension = alpha * (y2 - y1);
                // `max`/`min` also absorb an infinite extension.
                let a = (y1 - extension).max(lo);
                let b = (y2 + extension).min(hi);
                *c = uniform(rng, a, b);
            }
        }
        Crossover::Sbx { eta } => {
            for (g, c) in child.iter_mut().enumerate() {
                let (lo, hi) = bounds[g];
                *c = sbx_gene(p1[g].clamp(lo, hi), p2[g].clamp(lo, hi), lo, hi, eta, rng);
            }
        }
    }
}

/// Returns one SBX child gene of parent genes `a` and `b` within `[lo, hi]`, as PyGAD's bounded
/// SBX does: a spread factor limited by the nearer bound, then one of the two symmetric children
/// chosen at random.
fn sbx_gene<R: Rng + ?Sized>(a: f64, b: f64, lo: f64, hi: f64, eta: f64, rng: &mut R) -> f64 {
    let (y1, y2) = min_max(a, b);
    if y2 - y1 < 1e-14 {
        return a;
    }
    let beta = 1.0 + 2.0 * (y1 - lo).min(hi - y2) / (y2 - y1);
    let alpha = 2.0 - beta.powf(-(eta + 1.0));
    let u: f64 = rng.random();
    let beta_q = if u <= 1.0 / alpha {
        (u * alpha).powf(1.0 / (eta + 1.0))
    } else {
        (1.0 / (2.0 - u * alpha)).powf(1.0 / (eta + 1.0))
    };
    let child = if rng.random::<f64>() < 0.5 {
        0.5 * ((y1 + y2) - beta_q * (y2 - y1))
    } else {
        0.5 * ((y1 + y2) + beta_q * (y2 - y1))
    };
    // Within the bounds by construction, up to rounding; a NaN (impossible for finite input)
    // would fall back to a parent.
    if child.is_nan() { a } else { child.clamp(lo, hi) }
}

fn min_max(a: f64, b: f64) -> (f64, f64) {
    if a <= b { (a, b) } else { (b, a) }
}

/// Mutates gene `g` of `child` (whose bounds are `(lo, hi)`).
fn mutate_gene<R: Rng + ?Sized>(mutation: Mutation, value: f64, lo: f64, hi: f64, rng: &mut R) -> f64 {
    match mutation {
        Mutation::RandomReplace => uniform(rng, lo, hi),
        Mutation::RandomAdd { min, max } => (value + uniform(rng, min, max)).clamp(lo, hi),
        Mutation::Gaussian { sigma } => (value + sigma * (hi - lo) * standard_normal(rng)).clamp(lo, hi),
    }
}

/// Mutates `child` in place within `bounds`.
///
/// With `count = Some(k)`, `k` distinct genes drawn uniformly are mutated (`scratch` holds one
/// index per gene); with `None`, each gene is mutated independently with `probability`.
pub(crate) fn mutate<R: Rng + ?Sized>(
    mutation: Mutation,
    count: Option<usize>,
    probability: f64,
    bounds: &[(f64, f64)],
    rng: &mut R,
    scratch: &mut [usize],
    child: &mut [f64],
) {
    let genes = child.len();
    match count {
        Some(k) => {
            // Partial Fisher–Yates shuffle: the first `k` entries are a uniform k-subset, in a
            // uniform order.
            for (i, s) in scratch.iter_mut().enumerate() {
                *s = i;
            }
            for i in 0..k {
                let j = rng.random_range(i..genes);
                scratch.swap(i, j);
                let g = scratch[i];
                let (lo, hi) = bounds[g];
                child[g] = mutate_gene(mutation, child[g], lo, hi, rng);
            }
        }
        None => {
            for (g, c) in child.iter_mut().enumerate() {
                if rng.random::<f64>() < probability {
                    let (lo, hi) = bounds[g];
                    *c = mutate_gene(mutation, *c, lo, hi, rng);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Random bounds (some degenerate), and two parents inside them.
    fn bounds_and_parents() -> impl Strategy<Value = (Vec<(f64, f64)>, Vec<f64>, Vec<f64>)> {
        prop::collection::vec((-1e3..1e3f64, 0.0..1e3f64, any::<bool>(), 0.0..=1.0f64, 0.0..=1.0f64), 1..12).prop_map(
            |genes| {
                let mut bounds = Vec::new();
                let mut p1 = Vec::new();
                let mut p2 = Vec::new();
                for (lo, width, degenerate, s1, s2) in genes {
                    let hi = if degenerate { lo } else { lo + width };
                    bounds.push((lo, hi));
                    p1.push((lo + s1 * (hi - lo)).clamp(lo, hi));
                    p2.push((lo + s2 * (hi - lo)).clamp(lo, hi));
                }
                (bounds, p1, p2)
            },
        )
    }

    fn crossovers() -> impl Strategy<Value = Crossover> {
        prop_oneof![
            Just(Crossover::SinglePoint),
            Just(Crossover::Uniform),
            (0.0..5.0f64).prop_map(|alpha| Crossover::Blend { alpha }),
            (1e-3..100.0f64).prop_map(|eta| Crossover::Sbx { eta }),
        ]
    }

    fn mutations() -> impl Strategy<Value = Mutation> {
        prop_oneof![
            Just(Mutation::RandomReplace),
            (-1e4..1e4f64, 0.0..1e4f64).prop_map(|(min, w)| Mutation::RandomAdd { min, max: min + w }),
            (0.0..10.0f64).prop_map(|sigma| Mutation::Gaussian { sigma }),
        ]
    }

    fn in_bounds(genes: &[f64], bounds: &[(f64, f64)]) -> bool {
        genes.iter().zip(bounds).all(|(&x, &(lo, hi))| lo <= x && x <= hi)
    }

    proptest! {
        #[test]
        fn crossover_children_stay_in_bounds(
            (bounds, p1, p2) in bounds_and_parents(),
            op in crossovers(),
            seed in any::<u64>(),
        ) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut child = vec![f64::NAN; bounds.len()];
            for _ in 0..20 {
                crossover(op, &p1, &p2, &bounds, &mut rng, &mut child);
                prop_assert!(in_bounds(&child, &bounds), "{op:?}: {child:?} outside {bounds:?}");
            }
        }

        #[test]
        fn copying_crossovers_take_every_gene_from_a_parent(
            (bounds, p1, p2) in bounds_and_parents(),
            uniform_op in any::<bool>(),
            seed in any::<u64>(),
        ) {
            let op = if uniform_op { Crossover::Uniform } else { Crossover::SinglePoint };
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut child = vec![f64::NAN; bounds.len()];
            crossover(op, &p1, &p2, &bounds, &mut rng, &mut child);
            for g in 0..child.len() {
                prop_assert!(child[g] == p1[g] || child[g] == p2[g]);
            }
            if !uniform_op {
                // A single cut: once a gene differs from the first parent's (and equals the
                // second's), every later gene equals the second parent's.
                let first_from_p2 = (0..child.len()).find(|&g| child[g] != p1[g]);
                if let Some(cut) = first_from_p2 {
                    prop_assert!((cut..child.len()).all(|g| child[g] == p2[g]));
                }
            }
        }

        #[test]
        fn mutations_stay_in_bounds(
            (bounds, p1, _p2) in bounds_and_parents(),
            op in mutations(),
            share in 0.0..=1.0f64,
            by_probability in any::<bool>(),
            seed in any::<u64>(),
        ) {
            let genes = bounds.len();
            let k = ((share * genes as f64) as usize).clamp(1, genes);
            let count = if by_probability { None } else { Some(k) };
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut scratch = vec![0; genes];
            let mut child = p1.clone();
            for _ in 0..20 {
                mutate(op, count, share, &bounds, &mut rng, &mut scratch, &mut child);
                prop_assert!(in_bounds(&child, &bounds), "{op:?}: {child:?} outside {bounds:?}");
            }
        }

        #[test]
        fn a_counted_mutation_changes_at_most_k_genes(
            genes in 1usize..20,
            k_share in 0.0..=1.0f64,
            seed in any::<u64>(),
        ) {
            let k = ((k_share * genes as f64) as usize).clamp(1, genes);
            let bounds = vec![(0.0, 1.0); genes];
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut scratch = vec![0; genes];
            // Start outside the range drawn by the replacement so every mutated gene changes.
            let mut child = vec![f64::NAN; genes];
            mutate(Mutation::RandomReplace, Some(k), 0.0, &bounds, &mut rng, &mut scratch, &mut child);
            prop_assert_eq!(child.iter().filter(|x| !x.is_nan()).count(), k);
        }

        #[test]
        fn selections_return_population_indices(
            fitness in prop::collection::vec(prop_oneof![Just(f64::NAN), -1e6..1e6f64], 2..40),
            parents_share in 0.0..=1.0f64,
            size in 1usize..6,
            seed in any::<u64>(),
        ) {
            let population = fitness.len();
            let parents_n = ((parents_share * population as f64) as usize).clamp(1, population);
            let mut order: Vec<usize> = (0..population).collect();
            sort_best_first(&mut order, &fitness);
            let mut rank = vec![0; population];
            for (position, &i) in order.iter().enumerate() {
                rank[i] = position;
            }
            // The order is best first, NaN last.
            for w in order.windows(2) {
                prop_assert!(fitness_cmp(fitness[w[0]], fitness[w[1]]) != Ordering::Less);
            }
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut parents = vec![usize::MAX; parents_n];
            for selection in [Selection::SteadyState, Selection::Tournament { size }, Selection::Rank] {
                select(selection, &order, &rank, &mut rng, &mut parents);
                prop_assert!(parents.iter().all(|&p| p < population));
            }
            select(Selection::SteadyState, &order, &rank, &mut rng, &mut parents);
            // No unselected individual is better than a selected one.
            let worst_selected = parents.iter().map(|&p| rank[p]).max().unwrap_or(0);
            prop_assert_eq!(worst_selected, parents_n - 1);
        }
    }

    #[test]
    fn nan_is_the_worst_fitness() {
        assert!(is_better(f64::NEG_INFINITY, f64::NAN));
        assert!(!is_better(f64::NAN, f64::NEG_INFINITY));
        assert!(!is_better(f64::NAN, f64::NAN));
        assert!(is_better(1.0, 0.5));
        let fitness = [0.0, f64::NAN, 3.0, -1.0, 3.0];
        let mut order: Vec<usize> = (0..fitness.len()).collect();
        sort_best_first(&mut order, &fitness);
        assert_eq!(order, [2, 4, 0, 3, 1]);
    }

    #[test]
    fn tournament_and_rank_selection_favour_the_best() {
        // Individual i has fitness i: the best is the last.
        let population = 20;
        let fitness: Vec<f64> = (0..population).map(|i| i as f64).collect();
        let mut order: Vec<usize> = (0..population).collect();
        sort_best_first(&mut order, &fitness);
        let mut rank = vec![0; population];
        for (position, &i) in order.iter().enumerate() {
            rank[i] = position;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut parents = vec![0; 20_000];
        let n = population as f64;
        for (selection, expected_mean) in [
            // The best of 3 uniform draws on 0..n: E[max] = sum_k P(max >= k).
            (Selection::Tournament { size: 3 }, (1..population).map(|k| 1.0 - (k as f64 / n).powi(3)).sum()),
            // Rank weights i + 1: mean sum (i (i + 1)) / sum (i + 1) = (2n - 2) / 3.
            (Selection::Rank, (2.0 * n - 2.0) / 3.0),
        ] {
            select(selection, &order, &rank, &mut rng, &mut parents);
            let mean = parents.iter().map(|&p| fitness[p]).sum::<f64>() / parents.len() as f64;
            assert!((mean - expected_mean).abs() < 0.3, "{selection:?}: mean {mean}, expected {expected_mean}");
        }
        select(Selection::Tournament { size: 1 }, &order, &rank, &mut rng, &mut parents);
        let mean = parents.iter().map(|&p| fitness[p]).sum::<f64>() / parents.len() as f64;
        assert!((mean - (n - 1.0) / 2.0).abs() < 0.3, "a tournament of 1 is uniform: mean {mean}");
    }

    #[test]
    fn single_point_and_uniform_crossovers_mix_both_parents() {
        let genes = 5;
        let bounds = vec![(0.0, 1.0); genes];
        let (p1, p2) = (vec![0.0; genes], vec![1.0; genes]);
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut child = vec![0.5; genes];
        // Single point: the cut is uniform in 0..genes, so the child takes `genes - cut` genes
        // from the second parent, a suffix.
        let mut cuts = [0usize; 5];
        for _ in 0..10_000 {
            crossover(Crossover::SinglePoint, &p1, &p2, &bounds, &mut rng, &mut child);
            let from_p2 = child.iter().filter(|&&x| x == 1.0).count();
            assert!(from_p2 >= 1, "the cut is below the number of genes");
            assert!(child[genes - from_p2..].iter().all(|&x| x == 1.0));
            cuts[genes - from_p2] += 1;
        }
        for (cut, &count) in cuts.iter().enumerate() {
            assert!((1_800..2_200).contains(&count), "cut {cut} drawn {count} times in 10000");
        }
        // Uniform: each gene comes from the second parent half of the time.
        let mut from_p2 = 0;
        for _ in 0..10_000 {
            crossover(Crossover::Uniform, &p1, &p2, &bounds, &mut rng, &mut child);
            from_p2 += child.iter().filter(|&&x| x == 1.0).count();
        }
        assert!((24_000..26_000).contains(&from_p2), "{from_p2} of 50000 genes from the second parent");
    }

    #[test]
    fn mutations_move_the_genes_as_documented() {
        let bounds = [(-10.0, 10.0)];
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        let mut scratch = [0];
        let n = 20_000;
        let (mut sum, mut sum_sq, mut min, mut max) = (0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY);
        for _ in 0..n {
            let mut child = [1.0];
            mutate(
                Mutation::RandomAdd { min: -1.0, max: 0.5 },
                Some(1),
                0.0,
                &bounds,
                &mut rng,
                &mut scratch,
                &mut child,
            );
            min = min.min(child[0]);
            max = max.max(child[0]);
            sum += child[0];
        }
        // 1 + U(-1, 0.5): in [0, 1.5] with mean 0.75.
        assert!((0.0..0.01).contains(&min) && (1.49..=1.5).contains(&max), "[{min}, {max}]");
        assert!((sum / f64::from(n) - 0.75).abs() < 0.01);
        sum = 0.0;
        for _ in 0..n {
            let mut child = [1.0];
            mutate(Mutation::Gaussian { sigma: 0.01 }, Some(1), 0.0, &bounds, &mut rng, &mut scratch, &mut child);
            sum += child[0];
            sum_sq += (child[0] - 1.0).powi(2);
        }
        // 1 + N(0, (0.01 × 20)²).
        assert!((sum / f64::from(n) - 1.0).abs() < 0.01);
        assert!(((sum_sq / f64::from(n)).sqrt() - 0.2).abs() < 0.01);
        // Replacement covers the whole range, whatever the gene was.
        let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
        for _ in 0..n {
            let mut child = [1.0];
            mutate(Mutation::RandomReplace, Some(1), 0.0, &bounds, &mut rng, &mut scratch, &mut child);
            min = min.min(child[0]);
            max = max.max(child[0]);
        }
        assert!(min < -9.99 && max > 9.99, "[{min}, {max}]");
        // A per-gene probability mutates about that share of the genes.
        let bounds = vec![(0.0, 1.0); 10];
        let mut scratch = vec![0; 10];
        let mut mutated = 0;
        for _ in 0..2_000 {
            let mut child = vec![f64::NAN; 10];
            mutate(Mutation::RandomReplace, None, 0.3, &bounds, &mut rng, &mut scratch, &mut child);
            mutated += child.iter().filter(|x| !x.is_nan()).count();
        }
        assert!((5_700..6_300).contains(&mutated), "{mutated} of 20000 genes mutated");
    }

    #[test]
    fn standard_normal_has_unit_variance() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.02, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
    }

    #[test]
    fn blend_and_sbx_spread_around_the_parents() {
        let bounds = [(-10.0, 10.0)];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut child = [0.0];
        let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
        for _ in 0..10_000 {
            crossover(Crossover::Blend { alpha: 0.5 }, &[0.0], &[1.0], &bounds, &mut rng, &mut child);
            min = min.min(child[0]);
            max = max.max(child[0]);
        }
        // BLX-0.5 of 0 and 1 covers [-0.5, 1.5].
        assert!((-0.5..-0.45).contains(&min), "min {min}");
        assert!((1.45..=1.5).contains(&max), "max {max}");
        // SBX with a large eta stays close to the parents, on both sides.
        let (mut below, mut above, mut far) = (0, 0, 0);
        for _ in 0..10_000 {
            crossover(Crossover::Sbx { eta: 30.0 }, &[0.0], &[1.0], &bounds, &mut rng, &mut child);
            if child[0] < 0.5 {
                below += 1
            } else {
                above += 1
            }
            if child[0] < -0.5 || child[0] > 1.5 {
                far += 1
            }
        }
        assert!(below > 4_500 && above > 4_500, "{below} below, {above} above the mean");
        assert!(far < 50, "{far} children far from the parents");
    }
}
