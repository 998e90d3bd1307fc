//! The integration tests of `omnipbc-sim`, one module per subject, in one test binary
//! (`cargo test -p omnipbc-sim --test it`; one module: `... --test it wheels::`). Proptest keeps
//! the failures it finds in `tests/proptest-regressions/<module>.txt`.

mod alloc;
mod analysis;
mod chatter;
mod checks;
mod closed_loop;
mod contact_aware;
mod controllers;
mod delay;
mod events;
mod held_gauss;
mod identify;
mod kinds;
mod layout;
mod odometry;
mod plant_true;
mod plants;
mod rng;
mod sampled;
mod scenario_controllers;
mod shared_reference;
mod stability;
mod state_columns;
mod sweep;
mod tabulated;
mod text;
mod timeseries;
mod tune;
mod wheels;
