//! The integration tests of the `omnipbc` binary, one module per subject, in one test binary
//! (`cargo test -p omnipbc-cli --test it`; one module: `... --test it fuzz::`). Their inputs
//! are in `tests/seeds/`, `tests/corpus/` and `scenarios/`, the golden outputs in
//! `tests/golden/`.

mod analysis_cli;
mod browser;
mod cli;
mod common;
mod compare;
mod determinism;
mod errors;
mod export_c;
mod faults;
mod firmware;
mod fuzz;
mod fuzz_dirs;
mod golden;
mod identify_cli;
mod kinds_cli;
mod limits;
mod mcap;
mod outdir;
mod tune_cli;
mod wheels_cli;
