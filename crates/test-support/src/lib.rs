//! # gridnav-test-support
//!
//! What the workspace's tests share and its libraries do not offer: the packed fuzz corpora
//! the tests replay ([`fuzz_corpus`]), invariants of generated maps ([`invariants`]) and
//! hand-drawn worlds ([`drawn`]). A
//! dev-dependency only, never published.

pub mod drawn;
pub mod fuzz_corpus;
pub mod invariants;
