//! A camera TOML file (`--camera FILE.toml`).
#![no_main]
use libfuzzer_sys::fuzz_target;

mod common;

fuzz_target!(|data: &[u8]| graspcaps::hostile::run("camera", data, &common::scratch()));
