//! The object catalog's TOML, pointing at a mesh beside it (`box.obj`, a box).
#![no_main]
use libfuzzer_sys::fuzz_target;

mod common;

fuzz_target!(|data: &[u8]| graspcaps::hostile::run("catalog", data, &common::scratch()));
