//! The integration tests of `omnipbc-sim`, one module per subject, in one test binary
//! (`cargo test -p omnipbc-sim --test it`; one module: `... --test it wheels::`). Proptest keeps
//! the failures it finds in `tests/proptest-regressions/<module>.txt`.

mod chatter;
mod closed_loop;
mod contact_aware;
mod controllers;
mod delay;
mod odometry;
mod plant_true;
mod scenario_controllers;
mod state_columns;
mod wheels;
