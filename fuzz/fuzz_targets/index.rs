//! The attempt index beside a small log, and the log opened through it.
#![no_main]
use libfuzzer_sys::fuzz_target;

mod common;

fuzz_target!(|data: &[u8]| graspcaps::hostile::run("index", data, &common::scratch()));
