#![no_main]
//! Loading a SMPL-X .npz must never panic, whatever the bytes.
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    posa::fuzzing::load_smplx_bytes(data);
});
