//! CDR decoding of every message type the reader decodes, each with its validation, and a depth
//! image converted to metres.
#![no_main]
use libfuzzer_sys::fuzz_target;

mod common;

fuzz_target!(|data: &[u8]| graspcaps::hostile::run("cdr", data, &common::scratch()));
