//! Each example started by hand outside a graph says what it lacks and exits with an error, no
//! panic. (Being this package's test also has `cargo test` build the examples, which the graph's
//! tests in tests/nodes.rs then fly.)

use std::process::Command;

fn refused(exe: &str, needle: &str) {
    let out = Command::new(exe)
        .env_remove("SKYLOOP_LAUNCH")
        .env_remove("SKYLOOP_VEHICLE")
        .env_remove("SKYLOOP_PREFIX")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{exe} ran outside a graph: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains(needle),
        "{exe}: expected {needle:?} in {err:?}"
    );
}

#[test]
fn a_law_of_your_own_names_the_launch_it_needs() {
    refused(
        env!("CARGO_BIN_EXE_my-position-law"),
        "SKYLOOP_LAUNCH is not set",
    );
}

#[test]
fn the_state_printer_names_the_vehicle_it_needs() {
    refused(
        env!("CARGO_BIN_EXE_print-state"),
        "SKYLOOP_VEHICLE is not set",
    );
}
