//! `include/skyloop_node.h` is generated from the C library's Rust sources and the sample types:
//! this test regenerates it and fails if the committed header differs (bless with
//! `SKYLOOP_BLESS=1`), so that no declaration or sample layout in it is ever copied by hand.

use std::path::Path;

#[test]
fn the_header_is_generated_from_the_sources() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header")
        .write(&mut generated);
    let generated = String::from_utf8(generated).expect("a header is text");
    let path = dir.join("include/skyloop_node.h");
    if std::env::var_os("SKYLOOP_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("writing the header");
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "{} is stale: regenerate it with SKYLOOP_BLESS=1 cargo test --release --workspace --test header",
        path.display()
    );
}
