//! Many solves at once: jobs spread over rayon's threads with one workspace per thread, results
//! in input order and identical to solving the jobs one after the other.

use rayon::prelude::*;

use crate::config::Target;
use crate::error::IkError;
use crate::solver::{IkReport, IkSolver};

/// One solve of a batch: a seed (a full configuration) and one target per tip.
#[derive(Clone, Copy, Debug)]
pub struct IkJob<'a> {
    /// The seed.
    pub seed: &'a [f64],
    /// One target per tip, in the solver's tip order.
    pub targets: &'a [Target],
}

/// The result of one job: the configuration and the report.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    /// The full configuration (the seed with the active variables replaced).
    pub q: Vec<f64>,
    /// How the solve went.
    pub report: IkReport,
}

impl IkSolver {
    /// Solves every job, in parallel on the current rayon pool, and returns the results in input
    /// order. Job `i` draws its restarts from random stream `i`, so that without a time budget
    /// the results are the same bits as [`IkSolver::solve_batch_sequential`] whatever the number
    /// of threads. A job with bad input gets its error; the others are unaffected.
    pub fn solve_batch(&self, jobs: &[IkJob<'_>]) -> Vec<Result<IkSolution, IkError>> {
        jobs.par_iter()
            .enumerate()
            .map_init(|| self.workspace(), |ws, (i, job)| self.solve_job(job, i as u64, ws))
            .collect()
    }

    /// The same as [`IkSolver::solve_batch`] on the calling thread only.
    pub fn solve_batch_sequential(&self, jobs: &[IkJob<'_>]) -> Vec<Result<IkSolution, IkError>> {
        let mut ws = self.workspace();
        jobs.iter().enumerate().map(|(i, job)| self.solve_job(job, i as u64, &mut ws)).collect()
    }

    fn solve_job(&self, job: &IkJob<'_>, stream: u64, ws: &mut crate::IkWorkspace) -> Result<IkSolution, IkError> {
        let mut q = vec![0.0; self.num_variables()];
        let report = self.solve_stream(job.seed, job.targets, stream, ws, &mut q)?;
        Ok(IkSolution { q, report })
    }
}
