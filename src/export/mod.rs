//! Exports for independent model checkers.
//!
//! * [`prism`]: the Markov chain induced by π as a PRISM-language `dtmc`, with the label
//!   `"reliable"` on the region `G_f(π)` of Definition 1 (Eq. 2) and the dataset states inside it
//!   as initial states, so that Definition 2 (reliable policy) can be cross-checked with Storm or
//!   PRISM as `P>=1 [ G "reliable" ]` in every initial state. The encoding is specified in
//!   `theory/export-prism.md`; `tests/storm.rs` runs it through Storm.
//! * [`drn`]: the same chain in Storm's explicit DRN format, and the DRN reader that turns a
//!   model a Storm or PRISM user brings (with ζ, π and D from side tables) into an instance.

pub mod drn;
pub mod prism;

pub use drn::{drn, drn_any};
pub use prism::{
    ChainExport, PROPERTY, PROPERTY_FILTERED, PrismOptions, Reference, Undecided, prism, prism_any,
    properties_file, reference, reference_any,
};
