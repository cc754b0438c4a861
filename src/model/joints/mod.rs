//! Joints: constraints between body points and directions, and the augmented angle that
//! carries a joint's relative rotation as a coordinate (eq. 33).

pub mod angle;
pub mod prismatic;
pub mod revolute;
pub mod spatial;
