//! The operator's labels journal (JSON lines, possibly cut off mid-write).
#![no_main]
use libfuzzer_sys::fuzz_target;

mod common;

fuzz_target!(|data: &[u8]| graspcaps::hostile::run("journal", data, &common::scratch()));
