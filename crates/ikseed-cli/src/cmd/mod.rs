//! One module per subcommand: its clap arguments and its `run`.

pub mod collide;
pub mod eval;
pub mod fk;
pub mod ik;
pub mod map;
pub mod seed;
