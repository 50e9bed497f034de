//! The fuzz targets of luc's readers of user files, and the allocation bound they run under.
//!
//! The bodies live in `targets.rs` and the bound in `bound.rs` so that luc's own test
//! `tests/fuzz_corpus.rs` replays the committed corpora and regressions through the very same code,
//! under the same bound, without AFL.

#[path = "bound.rs"]
pub mod bound;
#[path = "targets.rs"]
pub mod targets;
