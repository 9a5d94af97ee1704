//! The automatic allowed-collision matrix, in the manner of MoveIt's Setup Assistant: adjacent
//! links, pairs that collide in the default configuration, and pairs that collide in none
//! ("never") or in (nearly) all ("always") of many random configurations inside the limits.
//!
//! Sampling is seeded and deterministic: the samples are cut into fixed blocks, block `b` draws
//! from a ChaCha8 generator seeded with the seed and set to stream `b`, and the per-pair counts
//! are integer sums, so the matrix is the same with one thread or many.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::acm::{AllowedCollisionMatrix, Reason, adjacent_links};
use crate::checker::{CheckerOptions, CollisionChecker};
use crate::error::CollisionError;

/// Options of [`generate_acm`].
#[derive(Clone, Debug, PartialEq)]
pub struct AcmOptions {
    /// The number of random configurations (MoveIt's Setup Assistant uses 10 000 by default; more
    /// samples find more rare collisions, so fewer pairs are wrongly marked "never").
    pub samples: usize,
    /// The seed of the random configurations.
    pub seed: u64,
    /// A pair that collides in at least this fraction of the samples is marked "always". 1 (the
    /// default) means in every sample; MoveIt uses 0.95.
    pub always_fraction: f64,
    /// The configuration for the "default" test; `None` means MoveIt's default state: every
    /// variable at 0, or at the middle of its range when 0 is outside it.
    pub default_configuration: Option<Vec<f64>>,
}

/// The random states an allowed-collision matrix is generated from by default: twice MoveIt
/// Setup Assistant's default sampling density (10 000), for `ikseed collide acm` and the seed
/// generator alike. On the Seednoid, PR2, TALOS and TIAGo++ it takes a few seconds; a larger
/// count only re-confirms pairs that never collide.
pub const DEFAULT_ACM_SAMPLES: usize = 20_000;

impl Default for AcmOptions {
    fn default() -> Self {
        AcmOptions { samples: DEFAULT_ACM_SAMPLES, seed: 0, always_fraction: 1.0, default_configuration: None }
    }
}

/// How often one link pair collided during sampling.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PairStatistics {
    /// The first link's name.
    pub first: String,
    /// The second link's name.
    pub second: String,
    /// The number of samples in which the pair collided.
    pub collisions: u64,
    /// The reason the pair is allowed, or `None` if it stays checked.
    pub reason: Option<Reason>,
}

/// The generated matrix and what it was made from.
#[derive(Clone, Debug, PartialEq)]
pub struct GeneratedAcm {
    /// The matrix: adjacent, default, always and never pairs.
    pub matrix: AllowedCollisionMatrix,
    /// Every pair of links with geometry that is not adjacent, in checker order, with its count.
    pub pairs: Vec<PairStatistics>,
    /// The number of samples drawn.
    pub samples: usize,
}

impl GeneratedAcm {
    /// The number of allowed pairs with this reason.
    pub fn count(&self, reason: &Reason) -> usize {
        self.matrix.allowed_pairs().filter(|(_, _, r)| *r == reason).count()
    }
}

/// The block size of the sampling (fixed, so that results do not depend on the thread count).
const BLOCK: usize = 256;

/// The default state of MoveIt: 0 where 0 is inside the limits, the middle of the range where it
/// is not.
pub fn default_configuration(model: &ikseed_kinematics::Model) -> Vec<f64> {
    model
        .variables()
        .iter()
        .map(|v| if v.lower <= 0.0 && 0.0 <= v.upper { 0.0 } else { 0.5 * (v.lower + v.upper) })
        .collect()
}

/// Generates the matrix for the robot of `checker` (its shapes; its own matrix, environment and
/// margin are ignored). Runs on the rayon thread pool; `progress` is called with the number of
/// samples each finished block drew (from several threads).
pub fn generate_acm(
    checker: &CollisionChecker,
    options: &AcmOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<GeneratedAcm, CollisionError> {
    if !(options.always_fraction > 0.0 && options.always_fraction <= 1.0) {
        return Err(CollisionError::Invalid(format!(
            "always_fraction must be in (0, 1], not {}",
            options.always_fraction
        )));
    }
    let model = checker.model().clone();
    // A checker of the same shapes with adjacency only: no matrix, no environment, no margin.
    let all = checker.unrestricted(CheckerOptions::default());
    let link_pairs = all.checked_link_pairs().to_vec();
    let default_q = match &options.default_configuration {
        Some(q) => q.clone(),
        None => default_configuration(&model),
    };
    let mut ws = all.workspace();
    let mut hits = Vec::new();
    all.colliding_link_pair_indices(&default_q, &mut ws, &mut hits)?;
    let mut in_default = vec![false; link_pairs.len()];
    for &h in &hits {
        in_default[h as usize] = true;
    }

    let blocks = options.samples.div_ceil(BLOCK);
    let counts: Vec<u64> = (0..blocks)
        .into_par_iter()
        .map_init(
            || (all.workspace(), vec![0.0; model.num_variables()], vec![0.0; model.num_variables()], Vec::new()),
            |(ws, unit, q, hits), b| {
                let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
                rng.set_stream(b as u64);
                let n = BLOCK.min(options.samples - b * BLOCK);
                let mut counts = vec![0u64; link_pairs.len()];
                for _ in 0..n {
                    for u in unit.iter_mut() {
                        *u = rng.random::<f64>();
                    }
                    model.configuration_from_unit(unit, q);
                    all.colliding_link_pair_indices(q, ws, hits).expect("sampled configurations are valid");
                    for &h in hits.iter() {
                        counts[h as usize] += 1;
                    }
                }
                progress(n);
                counts
            },
        )
        .reduce(
            || vec![0u64; link_pairs.len()],
            |mut a, b| {
                for (x, y) in a.iter_mut().zip(b) {
                    *x += y;
                }
                a
            },
        );

    let mut matrix = AllowedCollisionMatrix::new();
    for (a, b) in adjacent_links(&model) {
        matrix.allow(&model.link(a).name, &model.link(b).name, Reason::Adjacent);
    }
    let always_at = ((options.always_fraction * options.samples as f64).ceil() as u64).max(1);
    let mut pairs = Vec::with_capacity(link_pairs.len());
    for (k, &(a, b)) in link_pairs.iter().enumerate() {
        let c = counts[k];
        let reason = if in_default[k] {
            Some(Reason::Default)
        } else if options.samples > 0 && c >= always_at {
            Some(Reason::Always)
        } else if options.samples > 0 && c == 0 {
            Some(Reason::Never)
        } else {
            None
        };
        let (na, nb) = (&model.link(a).name, &model.link(b).name);
        if let Some(r) = &reason {
            matrix.allow(na, nb, r.clone());
        }
        pairs.push(PairStatistics { first: na.clone(), second: nb.clone(), collisions: c, reason });
    }
    Ok(GeneratedAcm { matrix, pairs, samples: options.samples })
}
