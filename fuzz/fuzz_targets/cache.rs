//! The replay cache file next to a log.
#![no_main]
use libfuzzer_sys::fuzz_target;

mod common;

fuzz_target!(|data: &[u8]| graspcaps::hostile::run("cache", data, &common::scratch()));
