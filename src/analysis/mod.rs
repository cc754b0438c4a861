//! What is learned from a model and its runs: the internal dynamics of servo problems and the
//! summary figures of a run.

pub mod internal;
pub mod percussion;
pub mod summary;
