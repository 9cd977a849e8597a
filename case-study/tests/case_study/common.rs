//! Test helpers shared with the core crate's tests (tests/lanecast/common/ in the
//! repository root); each binary uses part of them.
#![allow(dead_code)]

#[path = "../../../tests/lanecast/common/chain.rs"]
pub mod chain;
#[path = "../../../tests/lanecast/common/interrupt.rs"]
pub mod interrupt;
#[path = "../../../tests/lanecast/common/scratch.rs"]
pub mod scratch;
