//! Compiles the project's protobuf schemas (`schemas/wavestrike/v1/*.proto`) without `protoc`:
//! `protox` parses them into a FileDescriptorSet (imports included, as MCAP readers need), which
//! is written to OUT_DIR for `include_bytes!` as the MCAP schema data, and `prost-build`
//! generates the Rust types from the same set.

use std::path::{Path, PathBuf};

fn main() {
    println!("cargo:rerun-if-changed=schemas");
    let root = Path::new("schemas");
    let Ok(dir) = std::fs::read_dir(root.join("wavestrike/v1")) else {
        // Nothing to compile (a checkout without schemas/ that shares this build script's
        // cached binary through a common target directory): generate nothing.
        return;
    };
    let mut files: Vec<PathBuf> = dir
        .map(|e| e.expect("readable schema directory").path())
        .filter(|p| p.extension().is_some_and(|x| x == "proto"))
        .map(|p| p.strip_prefix(root).expect("under schemas").to_path_buf())
        .collect();
    // Sorted so the descriptor set (and so every MCAP file) is byte-identical on every machine.
    files.sort();
    for f in &files {
        println!("cargo:rerun-if-changed={}", root.join(f).display());
    }
    let mut compiler = protox::Compiler::new([root]).expect("protox compiler");
    compiler.include_imports(true).include_source_info(true);
    compiler
        .open_files(&files)
        .unwrap_or_else(|e| panic!("compiling schemas/: {e}"));
    let fds = compiler.file_descriptor_set();
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::write(
        out.join("wavestrike_descriptor_set.bin"),
        compiler.encode_file_descriptor_set(),
    )
    .expect("write descriptor set");
    prost_build::Config::new()
        .compile_fds(fds)
        .unwrap_or_else(|e| panic!("generating Rust from schemas/: {e}"));
}
