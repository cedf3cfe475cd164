//! A compressed depth frame (PNG, RVL, the compressedDepth header) decoded to metres.
#![no_main]
use libfuzzer_sys::fuzz_target;

mod common;

fuzz_target!(|data: &[u8]| graspcaps::hostile::run("depth", data, &common::scratch()));
