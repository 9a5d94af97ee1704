//! CMA-ES: it finds the optima of smooth and of min-of-terms functions in few evaluations, stays
//! in the bounds, stops when converged, runs the same to the bit on any thread count and with a
//! fitness cut below its cutoff, starts warm from given points, searches a coarse fitness first
//! and refines its best on the real one, and refuses bad settings.

use std::ops::ControlFlow;
use std::sync::Mutex;

use ikseed_ga::{Cmaes, CmaesConfig, GaError, GaResult, StopReason};

/// A rotated, badly scaled ellipsoid with its maximum 0 at (0.3, -1.2, 2.0, 0.7, -0.4, 1.1).
fn ellipsoid(x: &[f64]) -> f64 {
    let c = [0.3, -1.2, 2.0, 0.7, -0.4, 1.1];
    let d: Vec<f64> = x.iter().zip(c).map(|(a, b)| a - b).collect();
    let mut f = 0.0;
    for i in 0..d.len() {
        let u = d[i] + 0.5 * d[(i + 1) % d.len()];
        f += 10f64.powf(i as f64 / 2.0) * u * u;
    }
    -f
}

/// The seed generator's shape: the minimum of terms (one per step), each with its own gene and
/// shared ones; maximum 1 where every term is 1.
fn min_of_terms(x: &[f64]) -> f64 {
    let shared = (x[0] - 0.5).powi(2) + (x[1] + 0.25).powi(2);
    let a = 1.0 - shared - 2.0 * (x[2] - 1.0).powi(2);
    let b = 1.0 - shared - 3.0 * (x[3] + 0.5).powi(2);
    let c = 1.0 - 4.0 * shared - (x[2] + x[3] - 0.5).powi(2);
    a.min(b).min(c)
}

fn config(genes: usize) -> CmaesConfig {
    let mut c = CmaesConfig::new(vec![(-3.0, 3.0); genes]);
    c.seed = 5;
    c
}

#[test]
fn it_finds_the_optimum_of_an_ellipsoid_within_its_budget() {
    let mut c = config(6);
    c.tol_x = 1e-6;
    c.tol_fun = 1e-12;
    c.restarts = 0;
    let r = Cmaes::new(c).unwrap().run(ellipsoid);
    assert!(r.best_fitness > -1e-6, "{}", r.best_fitness);
    assert!(r.evaluations <= 5000, "{}", r.evaluations);
    assert_eq!(r.stop, StopReason::Converged);
    assert_eq!(r.history.len(), r.generations + 1);
}

#[test]
fn it_finds_the_optimum_of_a_minimum_of_terms() {
    let c = config(4);
    let r = Cmaes::new(c).unwrap().run(min_of_terms);
    // The maximum of the minimum: a, b and c meet below 1; a fine grid gives the reference.
    let mut reference = f64::NEG_INFINITY;
    let grid = |k: usize, n: usize, lo: f64, hi: f64| lo + (hi - lo) * k as f64 / n as f64;
    for i in 0..=40 {
        for j in 0..=40 {
            for k in 0..=40 {
                for l in 0..=40 {
                    let x = [
                        grid(i, 40, 0.3, 0.7),
                        grid(j, 40, -0.45, -0.05),
                        grid(k, 40, 0.5, 1.3),
                        grid(l, 40, -0.9, 0.1),
                    ];
                    reference = reference.max(min_of_terms(&x));
                }
            }
        }
    }
    assert!(r.best_fitness >= reference - 1e-4, "{} < {reference}", r.best_fitness);
    assert!(r.evaluations < 5000, "{}", r.evaluations);
}

#[test]
fn every_evaluated_point_is_inside_the_bounds_and_frozen_genes_never_move() {
    let mut c = CmaesConfig::new(vec![(0.0, 1.0), (2.0, 2.0), (-1.0, -0.5)]);
    c.max_evaluations = 1500;
    let seen = Mutex::new(Vec::new());
    // The optimum lies outside the box: the search presses against the bounds.
    let r = Cmaes::new(c.clone()).unwrap().run(|x| {
        seen.lock().unwrap().push(x.to_vec());
        -((x[0] - 5.0).powi(2) + (x[2] + 4.0).powi(2))
    });
    let seen = seen.into_inner().unwrap();
    assert_eq!(seen.len(), r.evaluations);
    for x in &seen {
        assert!((0.0..=1.0).contains(&x[0]) && x[1] == 2.0 && (-1.0..=-0.5).contains(&x[2]), "{x:?}");
    }
    assert!((r.best_genes[0] - 1.0).abs() < 1e-6 && (r.best_genes[2] + 1.0).abs() < 1e-6, "{:?}", r.best_genes);
}

fn bumpy(x: &[f64]) -> f64 {
    min_of_terms(x) + 0.05 * (7.0 * x[0]).sin() * (5.0 * x[3]).cos()
}

fn run_on(threads: usize, c: &CmaesConfig, cut: bool) -> (GaResult, Vec<(usize, u64)>) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let cmaes = Cmaes::new(c.clone()).unwrap();
    let mut reports = Vec::new();
    let result = pool.install(|| {
        cmaes.run_with_cutoff(
            || (),
            |_: &mut (), x, cutoff| {
                let f = bumpy(x);
                // Below the cutoff any lower value will do.
                if cut && f < cutoff { f - 10.0 } else { f }
            },
            |r| {
                reports.push((r.generation, r.best_fitness.to_bits()));
                ControlFlow::Continue(())
            },
        )
    });
    (result, reports)
}

#[test]
fn one_and_two_threads_and_a_cut_fitness_give_bit_identical_runs() {
    let mut c = config(4);
    c.restarts = 2;
    c.max_evaluations = 3000;
    let (a, ra) = run_on(1, &c, false);
    for (threads, cut) in [(2, false), (1, true), (2, true), (3, true)] {
        let (b, rb) = run_on(threads, &c, cut);
        assert_eq!(a, b, "{threads} threads, cut {cut}");
        assert_eq!(ra, rb);
    }
    let mut other = c.clone();
    other.seed = 6;
    assert_ne!(run_on(1, &other, false).0.best_genes, a.best_genes);
}

#[test]
fn restarts_double_the_population_and_the_budget_is_kept() {
    let mut c = config(4);
    c.max_evaluations = 2000;
    c.restarts = 5;
    c.stall_iterations = 5;
    let r = Cmaes::new(c.clone()).unwrap().run(bumpy);
    assert!(r.evaluations <= 2000, "{}", r.evaluations);
    // Five restarts at 16, 32, 64, ... samples cannot all fit: the budget ends the run.
    assert_eq!(r.stop, StopReason::Completed);
    c.restarts = 0;
    let one = Cmaes::new(c).unwrap().run(bumpy);
    assert_eq!(one.stop, StopReason::Converged);
    assert!(one.evaluations < r.evaluations);
}

#[test]
fn a_warm_start_begins_at_the_given_point() {
    let mut c = config(4);
    c.initial = vec![vec![0.5, -0.25, 0.8, -0.3]];
    c.initial_samples = 0;
    c.sigma0 = 0.01;
    c.restarts = 0;
    let seen = Mutex::new(Vec::new());
    let r = Cmaes::new(c).unwrap().run(|x| {
        seen.lock().unwrap().push(x.to_vec());
        min_of_terms(x)
    });
    let seen = seen.into_inner().unwrap();
    assert_eq!(seen[0], vec![0.5, -0.25, 0.8, -0.3]);
    // Small steps around it: the next points are near it.
    assert!(seen[1..13].iter().all(|x| x.iter().zip(&seen[0]).all(|(a, b)| (a - b).abs() < 0.3)));
    assert!(r.best_fitness >= min_of_terms(&seen[0]));
}

#[test]
fn the_callback_stops_the_run() {
    let c = config(4);
    let r = Cmaes::new(c).unwrap().run_with_cutoff(
        || (),
        |_: &mut (), x, _| bumpy(x),
        |r| if r.generation == 3 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) },
    );
    assert_eq!((r.generations, r.stop), (3, StopReason::Callback));
    assert_eq!(r.evaluations, 100 + 3 * 16);
}

#[test]
fn bad_settings_are_refused() {
    let err = |f: &dyn Fn(&mut CmaesConfig)| {
        let mut c = config(3);
        f(&mut c);
        Cmaes::new(c).unwrap_err()
    };
    assert_eq!(err(&|c| c.bounds.clear()), GaError::NoGenes);
    assert!(matches!(err(&|c| c.bounds[1] = (1.0, 0.0)), GaError::InvertedBounds { gene: 1, .. }));
    assert!(matches!(err(&|c| c.bounds[0] = (f64::NAN, 0.0)), GaError::NonFiniteBounds { gene: 0, .. }));
    for (f, what) in [
        (&(|c: &mut CmaesConfig| c.population = 3) as &dyn Fn(&mut CmaesConfig), "population"),
        (&|c| c.sigma0 = 0.0, "sigma0"),
        (&|c| c.parents = Some(16), "parents"),
        (&|c| c.refine_sigma = 0.0, "refine_sigma"),
        (&|c| c.refine_sigma = 2.0, "refine_sigma"),
        (&|c| c.coarse_evaluations = c.max_evaluations, "coarse_evaluations"),
        (&|c| c.parents = Some(0), "parents"),
        (&|c| c.sigma0 = 1.5, "sigma0"),
        (&|c| c.tol_x = f64::NAN, "tol_x"),
        (&|c| c.tol_fun = -1.0, "tol_fun"),
        (&|c| c.stall_iterations = 0, "stall_iterations"),
        (&|c| c.max_evaluations = 0, "max_evaluations"),
        (&|c| c.initial_samples = 0, "initial point"),
        (&|c| c.initial_samples = usize::MAX, "initial samples"),
        (&|c| c.restarts = 40, "population"),
    ] {
        let e = err(f).to_string();
        assert!(e.contains(what), "{e}");
    }
    assert!(matches!(err(&|c| c.initial = vec![vec![0.0; 2]]), GaError::InitialIndividualLength { .. }));
    assert!(matches!(err(&|c| c.initial = vec![vec![0.0, 9.0, 0.0]]), GaError::InitialGeneOutOfBounds { gene: 1, .. }));
}

/// A coarse fitness for [`bumpy`]: lower everywhere, its optimum near `bumpy`'s.
fn rough(x: &[f64]) -> f64 {
    min_of_terms(x) - 0.1 - 0.02 * (x[0] - 0.5).abs()
}

type Seen = Mutex<Vec<(bool, Vec<f64>)>>;

/// A report's `(generation, evaluations, coarse, best bits)`.
type Report = (usize, usize, bool, u64);

/// A coarse-to-fine run of `c` on `threads` threads (with a fitness cut below its cutoff when
/// `cut`): the result, the reports `(generation, evaluations, coarse, best bits)` and every point
/// each fitness saw (coarse or not) in evaluation order per batch.
fn coarse_to_fine(threads: usize, c: &CmaesConfig, cut: bool) -> (GaResult, Vec<Report>, Seen) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let seen = Mutex::new(Vec::new());
    let value = |f: fn(&[f64]) -> f64, coarse: bool| {
        let seen = &seen;
        move |_: &mut (), x: &[f64], cutoff: f64| {
            seen.lock().unwrap().push((coarse, x.to_vec()));
            let v = f(x);
            if cut && v < cutoff { v - 10.0 } else { v }
        }
    };
    let mut reports = Vec::new();
    let result = pool.install(|| {
        Cmaes::new(c.clone()).unwrap().run_coarse_to_fine(
            || (),
            value(rough, true),
            value(bumpy, false),
            |r| {
                reports.push((r.generation, r.evaluations, r.coarse, r.best_fitness.to_bits()));
                ControlFlow::Continue(())
            },
        )
    });
    (result, reports, seen)
}

#[test]
fn coarse_to_fine_searches_the_coarse_fitness_then_refines_its_best() {
    let mut c = config(4);
    c.coarse_evaluations = 800;
    c.max_evaluations = 2000;
    let (r, reports, seen) = coarse_to_fine(1, &c, false);
    let seen = seen.into_inner().unwrap();
    // The coarse search is the restarted search on the coarse fitness within its budget.
    let mut first = c.clone();
    (first.max_evaluations, first.coarse_evaluations) = (800, 0);
    let alone = Cmaes::new(first).unwrap().run(rough);
    let n = seen.iter().take_while(|(coarse, _)| *coarse).count();
    assert_eq!(n, alone.evaluations);
    assert!(n <= 800 && seen[n..].iter().all(|(coarse, _)| !coarse));
    assert_eq!(r.coarse_generations, alone.history.len());
    assert_eq!(r.history[..r.coarse_generations], alone.history[..]);
    // The refining run starts at the coarse best, in small steps, and ends on the real fitness.
    assert_eq!(seen[n].1, alone.best_genes);
    let step = c.refine_sigma * 6.0 * 4.0;
    assert!(
        seen[n + 1..n + 17].iter().all(|(_, x)| x.iter().zip(&alone.best_genes).all(|(a, b)| (a - b).abs() < step))
    );
    assert_eq!(r.best_fitness, bumpy(&r.best_genes));
    assert!(r.best_fitness >= bumpy(&alone.best_genes));
    assert_eq!(r.evaluations, seen.len());
    assert!(r.evaluations <= 2000);
    // The reports: the coarse ones first, then the refining run's, the counts going on.
    let k = reports.iter().take_while(|x| x.2).count();
    assert_eq!(k, r.coarse_generations);
    assert!(reports[k..].iter().all(|x| !x.2));
    // (A restart's first report shares the iteration number of the run before.)
    assert!(reports.windows(2).all(|w| w[1].0 >= w[0].0 && w[1].0 <= w[0].0 + 1 && w[1].1 > w[0].1));
    assert_eq!(reports[k].0, reports[k - 1].0 + 1);
    assert_eq!(reports[k].1, n + 1);
    assert_eq!(reports.last().unwrap().3, r.best_fitness.to_bits());
    // One history entry per report; the iterations count on.
    assert_eq!((reports.len(), reports.last().unwrap().0), (r.history.len(), r.generations));
    assert_eq!(r.generations, alone.generations + 1 + reports.len() - k - 1);
    // Bit-identical on any thread count and with a cut fitness.
    for (threads, cut) in [(2, false), (3, true)] {
        let (b, rb, _) = coarse_to_fine(threads, &c, cut);
        assert_eq!(r, b, "{threads} threads, cut {cut}");
        assert_eq!(reports, rb);
    }
    // Without a coarse budget it is the run on the real fitness.
    c.coarse_evaluations = 0;
    let (plain, _, seen) = coarse_to_fine(1, &c, false);
    assert!(seen.into_inner().unwrap().iter().all(|(coarse, _)| !coarse));
    assert_eq!(plain, Cmaes::new(c).unwrap().run(bumpy));
}

#[test]
fn a_coarse_to_fine_run_stopped_in_its_coarse_search_returns_the_real_fitness() {
    let mut c = config(4);
    c.coarse_evaluations = 800;
    let r = Cmaes::new(c).unwrap().run_coarse_to_fine(
        || (),
        |_: &mut (), x, _| rough(x),
        |_: &mut (), x, _| bumpy(x),
        |r| if r.generation == 3 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) },
    );
    assert_eq!(r.stop, StopReason::Callback);
    assert_eq!(r.best_fitness, bumpy(&r.best_genes));
    // Its best was found by the coarse search, then evaluated once more.
    assert_eq!((r.coarse_generations, r.evaluations), (4, 100 + 3 * 16 + 1));
}
