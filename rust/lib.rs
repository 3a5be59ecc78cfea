//! stepladder_env: a hybrid-dynamics simulator of the stepladder walker (Polach & Papáček),
//! after the hybrid state model ζ = (x, x_d) with flows f_k, guards s_i and jump maps Φ_i.
//!
//! Layers, bottom up: [`hybrid`] (generic hybrid core), [`model`] (the walker), [`sim`] (one
//! simulated walker with its bookkeeping), [`poincare`] (step-to-step maps), [`task`] (the RL
//! task), [`batch`] (N environments in parallel, on [`workers`]). Python bindings live in `py.rs` behind the
//! `python` feature.

// Index loops mirror the component-wise equations of MODEL.md; iterator chains would hide them.
#![allow(clippy::needless_range_loop)]

pub mod batch;
pub mod episodes;
pub mod hybrid;
pub mod model;
pub mod poincare;
pub mod rng;
pub mod sim;
pub mod snapshot;
pub mod task;
pub mod workers;

#[cfg(feature = "python")]
mod py;
