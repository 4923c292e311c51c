// Link with an rpath to the interpreter PYO3_PYTHON names (the venv's pyenv CPython),
// so the binary does not pick up Debian's libpython3.11 and its stdlib at run time.
// And build the C shim over SUMO's C++ library (libsumocpp.so in the venv's eclipse-sumo
// wheel) as a shared object of its own, loaded at run time with RTLD_LOCAL: linked into
// the binary, libsumocpp's symbols would be global and the Python libsumo (a second copy
// of SUMO) would bind to them.
use std::path::{Path, PathBuf};
use std::process::Command;

fn sumo_package(venv: &Path) -> PathBuf {
    let lib = venv.join("lib");
    std::fs::read_dir(&lib)
        .unwrap_or_else(|e| panic!("{}: {e} (run scripts/setup.sh)", lib.display()))
        .filter_map(|d| d.ok())
        .map(|d| d.path().join("site-packages").join("sumo"))
        .find(|p| p.join("include/libsumo/Simulation.h").exists() && p.join("lib64/libsumocpp.so").exists())
        .unwrap_or_else(|| {
            panic!(
                "no eclipse-sumo with include/libsumo and lib64/libsumocpp.so under {} (run scripts/setup.sh)",
                lib.display()
            )
        })
}

fn main() {
    pyo3_build_config::add_libpython_rpath_link_args();
    let shim = "cpp/sumocpp_shim.cpp";
    println!("cargo:rerun-if-changed={shim}");
    println!("cargo:rerun-if-env-changed=PYO3_PYTHON");
    println!("cargo:rerun-if-env-changed=CXX");
    let python = PathBuf::from(
        std::env::var_os("PYO3_PYTHON").expect("PYO3_PYTHON (set in .cargo/config.toml)"),
    );
    let venv = python
        .parent()
        .and_then(|b| b.parent())
        .expect("PYO3_PYTHON is <venv>/bin/python");
    let sumo = sumo_package(venv);
    let lib64 = sumo.join("lib64");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap()).join("libleaseway_sumocpp.so");
    let cxx = std::env::var("CXX").unwrap_or_else(|_| "c++".into());
    let status = Command::new(&cxx)
        .args(["-std=c++17", "-O2", "-fPIC", "-shared", "-Wall"])
        .arg(format!("-I{}", sumo.join("include").display()))
        .arg(shim)
        .arg(format!("-L{}", lib64.display()))
        .arg("-lsumocpp")
        .arg(format!("-Wl,-rpath,{}", lib64.display()))
        .arg("-o")
        .arg(&out)
        .status()
        .unwrap_or_else(|e| panic!("running {cxx}: {e} (install g++)"));
    assert!(status.success(), "{cxx} failed on {shim}");
    println!("cargo:rustc-env=LEASEWAY_SUMOCPP_SHIM={}", out.display());
}
