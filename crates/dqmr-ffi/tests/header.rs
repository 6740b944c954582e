//! include/dqmr.h is what cbindgen makes of src/lib.rs: a C program compiled against it calls
//! the functions this crate exports, with these layouts. `DQMR_BLESS=1` rewrites it.

use std::path::Path;

#[test]
fn header_is_current() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).unwrap();
    let mut generated = Vec::new();
    cbindgen::Builder::new().with_crate(crate_dir).with_config(config).generate().expect("cbindgen reads src/lib.rs").write(&mut generated);
    let generated = String::from_utf8(generated).unwrap();
    let header = crate_dir.join("include/dqmr.h");
    if std::env::var_os("DQMR_BLESS").is_some() {
        std::fs::write(&header, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&header).unwrap_or_default();
    assert!(committed == generated, "include/dqmr.h is not what cbindgen makes of src/lib.rs: run `DQMR_BLESS=1 cargo test -p dqmr-ffi --test header` and commit it");
}
