#![no_main]
//! Scene import must never panic on a valid GLB with one to three numbers of its JSON changed
//! (accessor indices, component types, counts), which random bytes seldom reach.
static DEMO_ROOM: &[u8] = include_bytes!("../../assets/scenes/demo_room.glb");

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Some(glb) = posa::fuzzing::mutate_glb(DEMO_ROOM, data) {
        posa::fuzzing::import_bytes(&glb, "glb");
    }
});
