//! The MCAP container and everything `graspcaps info` does with a log: the indexed and the
//! linear scan, every message of a known schema decoded and validated, the attempts resolved,
//! every attempt's depth frame fetched again and decoded.
#![no_main]
use libfuzzer_sys::fuzz_target;

mod common;

fuzz_target!(|data: &[u8]| graspcaps::hostile::run("container", data, &common::scratch()));
