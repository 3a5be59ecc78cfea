//! The stepladder walker of MODEL.md: parameters (§1), continuous dynamics (§2), contact and
//! impulsive maps (§3), guards and jumps as a hybrid system (§4), decorator sources (§5).

pub mod anchored;
pub mod contact;
pub mod decorator;
pub mod dynamics;
pub mod lu;
pub mod params;
pub mod single_support;
pub mod trig;
pub mod walker;
