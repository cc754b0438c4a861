//! The element kinds of a scenario, one file each: its spec (the keys of its entry) and its
//! build step into the shared build context (`scenario/context.rs`).

pub mod actuator;
pub mod coupling;
pub mod damper;
pub mod friction;
pub(crate) mod joints;
pub mod particle;
pub mod planar_body;
pub mod servo;
pub mod spatial_body;
pub mod spring;
pub mod start;
