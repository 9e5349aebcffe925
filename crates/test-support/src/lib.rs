//! # gridnav-test-support
//!
//! What the workspace's tests share and its libraries do not offer: the packed fuzz corpora
//! the tests replay ([`fuzz_corpus`]) and invariants of generated maps ([`invariants`]). A
//! dev-dependency only, never published.

pub mod fuzz_corpus;
pub mod invariants;
