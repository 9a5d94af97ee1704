//! Long calls: the work runs on a thread of its own with the GIL released, in a rayon pool of the
//! caller's size, while the calling thread waits and polls for signals (Ctrl-C), which only the
//! main thread can see. A signal, or an exception raised by a Python callback, sets a stop flag;
//! the work's own callbacks ([`Stop::check`]) end it there, and the call raises that exception.

use std::any::Any;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{RecvTimeoutError, channel};
use std::time::Duration;

use ikseed::ik::rayon::{ThreadPool, ThreadPoolBuilder};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// The most worker threads a call accepts (as the command line's `--threads`).
pub const MAX_THREADS: usize = 1024;

/// How often the waiting thread looks for signals.
const POLL: Duration = Duration::from_millis(50);

/// The stop flag of a long call, and the exception that set it.
#[derive(Debug, Default)]
pub struct Stop {
    flag: AtomicBool,
    error: Mutex<Option<PyErr>>,
}

/// The unwinding payload that ends a stopped call ([`Stop::check`]); never shown to anyone.
struct Stopped;

impl Stop {
    /// Whether the call is to stop.
    pub fn requested(&self) -> bool {
        self.flag.load(Ordering::Relaxed)
    }

    /// Stops the call with this exception (the first one is kept).
    pub fn fail(&self, e: PyErr) {
        let mut slot = self.error.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        slot.get_or_insert(e);
        self.flag.store(true, Ordering::Relaxed);
    }

    /// Ends the work here when the call is to stop: unwinds (without the panic hook, so nothing
    /// is printed) to [`run`], which raises the exception. For callbacks of the library's loops
    /// (a GA generation, a map build's progress), which have no other way to stop them.
    pub fn check(&self) {
        if self.requested() {
            resume_unwind(Box::new(Stopped));
        }
    }

    /// Calls a Python callable with `args` (attaching this thread to the interpreter); an
    /// exception it raises stops the call.
    pub fn call<A>(&self, callback: Option<&Py<PyAny>>, args: A)
    where
        A: for<'py> pyo3::call::PyCallArgs<'py>,
    {
        if let Some(cb) = callback
            && let Err(e) = Python::attach(|py| cb.call1(py, args).map(drop))
        {
            self.fail(e);
        }
    }

    fn take(&self) -> Option<PyErr> {
        self.error.lock().unwrap_or_else(std::sync::PoisonError::into_inner).take()
    }
}

/// A rayon pool of `threads` workers, or `None` for the global pool (all cores).
pub fn pool(threads: Option<usize>) -> PyResult<Option<ThreadPool>> {
    let Some(n) = threads else { return Ok(None) };
    if !(1..=MAX_THREADS).contains(&n) {
        return Err(PyValueError::new_err(format!("threads must be from 1 to {MAX_THREADS}, got {n}")));
    }
    ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map(Some)
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start {n} worker threads: {e}")))
}

/// Runs `work` with the GIL released, on a thread of its own in a pool of `threads` workers (the
/// global pool when `None`), while this thread polls for signals. Raises the exception that
/// stopped it (a KeyboardInterrupt, or a callback's), even when the work ran to its end.
pub fn run<T: Send>(py: Python<'_>, threads: Option<usize>, work: impl FnOnce(&Stop) -> T + Send) -> PyResult<T> {
    let pool = pool(threads)?;
    let stop = Stop::default();
    let (stop_ref, pool_ref) = (&stop, &pool);
    let (done, wait) = channel::<()>();
    let outcome: Result<T, Box<dyn Any + Send>> = py.detach(move || {
        std::thread::scope(|s| {
            let worker = s.spawn(move || {
                let r = catch_unwind(AssertUnwindSafe(|| match pool_ref {
                    Some(p) => p.install(|| work(stop_ref)),
                    None => work(stop_ref),
                }));
                let _ = done.send(());
                r
            });
            while let Err(RecvTimeoutError::Timeout) = wait.recv_timeout(POLL) {
                Python::attach(|py| {
                    if let Err(e) = py.check_signals() {
                        stop_ref.fail(e);
                    }
                });
            }
            worker.join().unwrap_or_else(|p| resume_unwind(p))
        })
    });
    match outcome {
        Ok(value) => match stop.take() {
            Some(e) => Err(e),
            None => Ok(value),
        },
        Err(payload) if payload.is::<Stopped>() => {
            Err(stop.take().unwrap_or_else(|| PyKeyboardInterrupt::new_err("interrupted")))
        }
        // A panic of the library is a bug: pyo3 raises it as a PanicException.
        Err(payload) => resume_unwind(payload),
    }
}

/// Runs `item(workspace, i)` for every `i` in `0..n` in parallel with the GIL released (as
/// [`run`]; one workspace per worker, from `workspace`), in input order. Once the call is to stop
/// the items not begun are skipped and the call raises; an item's error is raised as `error` of
/// its message, led by `name[i]`.
pub fn batch<W, T, E>(
    py: Python<'_>,
    threads: Option<usize>,
    n: usize,
    workspace: impl Fn() -> W + Send + Sync,
    item: impl Fn(&mut W, usize) -> Result<T, E> + Send + Sync,
    name: &str,
    error: impl Fn(String) -> PyErr,
) -> PyResult<Vec<T>>
where
    T: Send,
    E: Send + std::fmt::Display,
{
    use ikseed::ik::rayon::prelude::*;
    let results = run(py, threads, |stop| {
        (0..n)
            .into_par_iter()
            .map_init(&workspace, |ws, i| (!stop.requested()).then(|| item(ws, i)))
            .collect::<Vec<_>>()
    })?;
    results
        .into_iter()
        .enumerate()
        .map(|(i, r)| match r {
            Some(Ok(v)) => Ok(v),
            Some(Err(e)) => Err(error(format!("{name}[{i}]: {e}"))),
            None => Err(PyKeyboardInterrupt::new_err("interrupted")),
        })
        .collect()
}

/// A workspace kept by an object for its calls under the GIL: its own when free, a fresh one
/// when another thread is using it (calls never wait for each other).
#[derive(Debug)]
pub struct Scratch<W>(Mutex<W>);

impl<W> Scratch<W> {
    /// Keeps `ws`.
    pub fn new(ws: W) -> Scratch<W> {
        Scratch(Mutex::new(ws))
    }

    /// Calls `f` with the kept workspace, or with `make()` when it is in use.
    pub fn with<T>(&self, make: impl FnOnce() -> W, f: impl FnOnce(&mut W) -> T) -> T {
        match self.0.try_lock() {
            Ok(mut ws) => f(&mut ws),
            Err(_) => f(&mut make()),
        }
    }
}
