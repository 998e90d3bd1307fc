//! # omnipbc-py
//!
//! omnipbc from Python: the module `omnipbc` (docs/python.md), built by maturin from this
//! crate with the `python` feature. [`glue`] holds what the module does, in plain Rust
//! (tested by `cargo test`, no Python needed); the bindings in `py` (feature `python`) only
//! convert arguments and results, release the GIL while simulating, and turn errors and
//! panics into Python exceptions.
//!
//! This crate does not inherit the workspace's `unsafe_code = "forbid"` (see Cargo.toml):
//! pyo3's macros generate FFI glue marked `#[allow(unsafe_code)]`, which `forbid` rejects.
//! It denies `unsafe_code` instead; no code written here is `unsafe`.

#![warn(missing_docs)]

pub mod glue;
#[cfg(feature = "python")]
mod py;
