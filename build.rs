//! Builds the C++ shim in `wrapper/` against the system OpenVDB, generates its
//! Rust bindings with bindgen and links `openvdb` and `tbb`.
//!
//! `FUMEE_SANITIZE=address,undefined` (any `-fsanitize=` list) compiles the shim
//! with those sanitizers; see `scripts/shim_sanitize.sh` for the standalone
//! driver that runs the shim under AddressSanitizer and UBSan on damaged files.

use std::path::{Path, PathBuf};

const PACKAGES: &str = "libopenvdb-dev libboost-dev libclang-dev clang";

/// Stops the build with one line naming what is missing and how to install it.
fn fail(what: &str) -> ! {
    println!(
        "cargo:warning=fumee: {what}; install the Debian packages: apt-get install -y {PACKAGES}"
    );
    eprintln!("error: fumee: {what}; install the Debian packages: apt-get install -y {PACKAGES}");
    std::process::exit(1);
}

fn find_header(roots: &[&str], rel: &str) -> Option<PathBuf> {
    roots
        .iter()
        .map(|r| Path::new(r).join(rel))
        .find(|p| p.exists())
}

fn main() {
    println!("cargo:rerun-if-changed=wrapper/fumee_vdb.h");
    println!("cargo:rerun-if-changed=wrapper/fumee_vdb.cpp");
    println!("cargo:rerun-if-changed=wrapper/fumee_vdb_check.h");
    println!("cargo:rerun-if-changed=wrapper/fumee_vdb_check.cpp");
    println!("cargo:rerun-if-env-changed=FUMEE_SANITIZE");
    println!("cargo:rerun-if-env-changed=OPENVDB_INCLUDE_DIR");

    let extra = std::env::var("OPENVDB_INCLUDE_DIR").unwrap_or_default();
    let mut roots = vec!["/usr/include", "/usr/local/include"];
    if !extra.is_empty() {
        roots.insert(0, extra.as_str());
    }
    if find_header(&roots, "openvdb/openvdb.h").is_none() {
        fail("the OpenVDB headers (openvdb/openvdb.h) were not found");
    }
    if find_header(&roots, "boost/version.hpp").is_none() {
        fail("the Boost headers that OpenVDB needs (boost/version.hpp) were not found");
    }

    let mut build = cc::Build::new();
    build
        .cpp(true)
        .std("c++17")
        .file("wrapper/fumee_vdb.cpp")
        .file("wrapper/fumee_vdb_check.cpp")
        .include("wrapper")
        .flag_if_supported("-Wno-deprecated-declarations")
        .flag_if_supported("-Wno-unused-parameter")
        .opt_level(2);
    let sanitize = std::env::var("FUMEE_SANITIZE").unwrap_or_default();
    if !sanitize.is_empty() {
        build
            .flag(format!("-fsanitize={sanitize}"))
            .flag("-fno-omit-frame-pointer")
            .flag("-fno-sanitize-recover=all");
        for lib in sanitize.split(',') {
            match lib.trim() {
                "address" => println!("cargo:rustc-link-lib=dylib=asan"),
                "undefined" => println!("cargo:rustc-link-lib=dylib=ubsan"),
                _ => {}
            }
        }
    }
    if !extra.is_empty() {
        build.include(&extra);
    }
    if let Err(e) = build.try_compile("fumee_vdb") {
        fail(&format!("compiling wrapper/fumee_vdb.cpp failed ({e})"));
    }
    println!("cargo:rustc-link-lib=dylib=openvdb");
    println!("cargo:rustc-link-lib=dylib=tbb");
    // OpenVDB's half-float conversions live in Imath (inline in the headers).
    println!("cargo:rustc-link-lib=dylib=Imath");
    // The shim's own check decompresses value blocks as OpenVDB would.
    println!("cargo:rustc-link-lib=dylib=blosc");
    println!("cargo:rustc-link-lib=dylib=z");
    println!("cargo:rustc-link-lib=dylib=stdc++");

    let bindings = match std::panic::catch_unwind(|| {
        bindgen::Builder::default()
            .header("wrapper/fumee_vdb.h")
            .allowlist_function("fv_.*")
            .allowlist_type("Fv.*")
            .allowlist_var("FV_.*")
            .rustified_enum("Fv.*")
            .derive_default(true)
            .layout_tests(false)
            .generate()
    }) {
        Ok(Ok(b)) => b,
        Ok(Err(e)) => fail(&format!(
            "bindgen could not parse wrapper/fumee_vdb.h ({e})"
        )),
        Err(_) => fail("bindgen could not load libclang"),
    };
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR is set by cargo"));
    if let Err(e) = bindings.write_to_file(out.join("fumee_vdb_bindings.rs")) {
        fail(&format!("writing the bindings failed ({e})"));
    }
}
