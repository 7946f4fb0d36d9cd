//! Bakes libtorch's library folder into every binary of the package as an rpath, so nothing
//! needs LD_LIBRARY_PATH, and tells the code where it is (`TERRASWEEP_LIBTORCH_LIB`): the
//! learners load its CUDA library from there, and `terrasweep` checks it is there before it
//! hands a command to `terrasweep-full`. The crates that link libtorch depend on torch-sys
//! directly to see DEP_TCH_LIBTORCH_LIB; the root package (core only) reads LIBTORCH, which
//! .cargo/config.toml sets.

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    let lib = std::env::var("DEP_TCH_LIBTORCH_LIB").ok().or_else(|| {
        std::env::var("LIBTORCH")
            .ok()
            .map(|dir| format!("{}/lib", dir.trim_end_matches('/')))
    });
    if let Some(lib) = lib {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
        println!("cargo:rustc-env=TERRASWEEP_LIBTORCH_LIB={lib}");
    }
}
