//! Forces: gravity and springs (potentials), dampers and joint friction (dissipative
//! elements), prescribed torques (inputs).

pub mod damper;
pub mod friction;
pub mod gravity;
pub mod input;
pub mod spring;
pub mod tracking;
