//! Property suites for the `luc` checkers: each property cites the statement of the paper
//! ("Towards Reliable Offline Reinforcement Learning via Lyapunov Uncertainty Control", by its
//! definition, lemma or equation number) that it checks, and compares a checker with a
//! brute-force computation, with an invariance, or with a theorem proved about the checker.
//!
//! Case counts are bounded for CI (`PROPTEST_CASES` raises them); failing cases are persisted to
//! `properties/regressions/<suite>.txt`. The counterexamples in `fixtures/counterexamples/` were
//! found and shrunk by the searches in `thm1`, `prop3`, `prop1`, `prop2`, `thm2` and `lemmas`; regenerate them with
//! `cargo test --test properties -- --ignored regenerate`.

mod estimation;
mod r#gen; // `gen` is reserved in edition 2024: the module is `r#gen`, the file `gen.rs`
mod invariance;
mod lemma2;
mod lemmas;
mod lp;
mod lyapunov;
mod lyapunov_exists;
mod prop1;
mod prop2;
mod prop3;
mod region;
mod reliable;
mod thm1;
mod thm2;
