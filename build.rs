//! Bakes libtorch's library folder into every binary as an rpath when the `learn` feature is on,
//! so nothing needs LD_LIBRARY_PATH. torch-sys (a direct dependency for this reason) exports the
//! folder as DEP_TCH_LIBTORCH_LIB.

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if std::env::var_os("CARGO_FEATURE_LEARN").is_none() {
        return;
    }
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
        println!("cargo:rustc-env=TERRASWEEP_LIBTORCH_LIB={lib}");
    }
}
