#![doc = include_str!("../README.md")]

pub mod input;
#[cfg(feature = "proptest")]
pub mod mutate;
pub mod output;
pub mod xml;

pub use input::{MAX_INPUT_BYTES, open_regular, read_bytes, read_bytes_limited, read_text};
pub use output::{OutputSet, Recovery, StagedFile, WriteError, check_writable, fnv1a64, recover, write_atomic};
