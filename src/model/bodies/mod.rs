//! Bodies: planar and spatial director bodies (constant mass matrix, eqs. 15 and 22) and
//! particles.

pub mod particle;
pub mod planar;
pub mod spatial;
