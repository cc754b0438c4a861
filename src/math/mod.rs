//! The numerical kernels under the model: quadratic functions of the coordinates (and their
//! packed bank), the seam to the linear algebra (dense and sparse Newton matrices), Anderson
//! acceleration of chord iterations and box-constrained QPs. Nothing here knows a mechanism.

pub mod anderson;
pub mod boxqp;
pub mod linalg;
pub mod quadratic;
