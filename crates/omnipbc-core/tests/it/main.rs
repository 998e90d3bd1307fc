//! The integration tests of `omnipbc-core`, one module per subject, in one test binary
//! (`cargo test -p omnipbc-core --test it`; one module: `... --test it laws::`). Proptest keeps
//! the failures it finds in `tests/proptest-regressions/<module>.txt`.

mod controller;
mod energy;
mod laws;
mod model;
mod params;
mod tables;
