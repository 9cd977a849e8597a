//! Test helpers shared with the core crate's tests (tests/common/ in the
//! repository root); each binary uses part of them.
#![allow(dead_code)]

#[path = "../../../tests/common/chain.rs"]
pub mod chain;
#[path = "../../../tests/common/interrupt.rs"]
pub mod interrupt;
#[path = "../../../tests/common/scratch.rs"]
pub mod scratch;
