//! # omnipbc-sim
//!
//! Plants, integrators, the sampled-data loop, scenario files and metrics. The loop's order
//! is written down in [`sim`].

#![warn(missing_docs)]

pub mod analysis;
pub mod compare;
pub mod controllers;
pub mod hardware;
pub mod identify;
pub mod metrics;
pub mod model_doc;
pub mod noise;
pub mod ode;
pub mod odometry;
pub mod plant;
pub mod reference;
pub mod report;
pub mod rng;
pub mod sampled;
pub mod scenario;
pub use scenario::checks;
pub mod sim;
pub mod stability;
pub mod summary;
pub mod sweep;
pub mod text;
pub mod tune;
pub mod wheels;
pub mod wheels_report;

pub use plant::{NominalPlant, Plant};
pub use sim::{Outcome, Record, SimConfig, Simulator};
pub use wheels::WheelsPlant;
