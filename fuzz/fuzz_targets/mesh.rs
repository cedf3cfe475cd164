//! Catalog meshes: the same bytes as an STL and as an OBJ, each loaded as a catalog object.
#![no_main]
use libfuzzer_sys::fuzz_target;

mod common;

fuzz_target!(|data: &[u8]| graspcaps::hostile::run("mesh", data, &common::scratch()));
