//! One module per subcommand: its clap arguments and its `run`.

pub mod collide;
pub mod eval;
pub mod fk;
pub mod ik;
pub mod map;
pub mod robot;
pub mod seed;
pub mod view;

/// The most worker threads a command accepts: far beyond any machine's cores, far below what
/// would take the system down.
pub const MAX_THREADS: usize = 1024;

/// A rayon pool with `threads` workers (all cores when `None`), for `--threads`.
pub fn rayon_pool(threads: Option<usize>) -> anyhow::Result<ikseed::ga::rayon::ThreadPool> {
    let mut b = ikseed::ga::rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        anyhow::ensure!((1..=MAX_THREADS).contains(&n), "--threads must be from 1 to {MAX_THREADS}, got {n}");
        b = b.num_threads(n);
    }
    anyhow::Context::context(b.build(), "cannot start the worker threads")
}

/// The first item of a list that an earlier one repeats (a flag's value given twice).
pub fn first_repeat<T: PartialEq>(items: &[T]) -> Option<&T> {
    items.iter().enumerate().find(|(i, x)| items[..*i].contains(x)).map(|(_, x)| x)
}
