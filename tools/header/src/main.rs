//! crates/dqmr-ffi/include/dqmr.h is what cbindgen makes of crates/dqmr-ffi/src/lib.rs: a C
//! program compiled against it calls the functions that crate exports, with these layouts.
//! `make header` (part of `make test`) runs this and fails where the committed header is not current;
//! `cargo run -p dqmr-header -- --bless` rewrites it.

use std::path::Path;
use std::process::ExitCode;

fn main() -> ExitCode {
    let crate_dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../crates/dqmr-ffi"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).expect("crates/dqmr-ffi/cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new().with_crate(crate_dir).with_config(config).generate().expect("cbindgen reads src/lib.rs").write(&mut generated);
    let generated = String::from_utf8(generated).expect("a header in UTF-8");
    let header = crate_dir.join("include/dqmr.h");
    if std::env::args().any(|a| a == "--bless") {
        std::fs::write(&header, &generated).expect("include/dqmr.h written");
    }
    if std::fs::read_to_string(&header).unwrap_or_default() != generated {
        eprintln!("crates/dqmr-ffi/include/dqmr.h is not what cbindgen makes of src/lib.rs: run `cargo run -p dqmr-header -- --bless` and commit it");
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}
