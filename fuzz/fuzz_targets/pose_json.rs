#![no_main]
//! Parsing a pose file must never panic, whatever the bytes.
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    posa::fuzzing::pose_bytes(data);
});
