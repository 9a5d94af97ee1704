#![doc = include_str!("../README.md")]

pub mod bench;
pub mod peers;
pub mod summary;
pub mod tables;
pub mod tidy;
pub mod workspace;
