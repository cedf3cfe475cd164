//! A robot's URDF (`[robot] urdf`).
#![no_main]
use libfuzzer_sys::fuzz_target;

mod common;

fuzz_target!(|data: &[u8]| graspcaps::hostile::run("urdf", data, &common::scratch()));
