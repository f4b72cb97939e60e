#![no_main]
//! Scene import must never panic, whatever the bytes.
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    posa::fuzzing::import_bytes(data, "obj");
});
