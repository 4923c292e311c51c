// Link with an rpath to the interpreter PYO3_PYTHON names (the venv's pyenv CPython),
// so the binary does not pick up Debian's libpython3.11 and its stdlib at run time.
// And build the C shim over SUMO's C++ API twice, each a shared object of its own loaded
// at run time with RTLD_LOCAL:
// - over libsumocpp.so (the eclipse-sumo wheel's C++ library), for the libsumo-cpp
//   backend; linked into the binary, its symbols would be global and the Python libsumo
//   (a second copy of SUMO) would bind to them;
// - over the libsumo wheel's Python extension `_libsumo.so`, which exports the same C++
//   functions: loaded after Python imported that module, the dynamic loader binds it to
//   the very copy of SUMO that Python drives, so the libsumo backend reads it without
//   SWIG building Python objects for every value.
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
    let include = sumo.join("include");
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").unwrap());
    let cpp = out_dir.join("libleaseway_sumocpp.so");
    build_shim(shim, &include, &sumo.join("lib64"), "sumocpp", &cpp);
    println!("cargo:rustc-env=LEASEWAY_SUMOCPP_SHIM={}", cpp.display());
    let pylib = sumo.with_file_name("libsumo");
    assert!(
        pylib.join("_libsumo.so").exists(),
        "no libsumo/_libsumo.so beside {} (run scripts/setup.sh)",
        sumo.display()
    );
    // Rebuilt when setup.sh reinstalls the wheels: the libsumo backend checks at run time
    // that its shim is bound to the module Python imported.
    println!(
        "cargo:rerun-if-changed={}",
        pylib.join("_libsumo.so").display()
    );
    println!(
        "cargo:rerun-if-changed={}",
        sumo.join("lib64/libsumocpp.so").display()
    );
    let py = out_dir.join("libleaseway_pysumo.so");
    build_shim(shim, &include, &pylib, ":_libsumo.so", &py);
    println!("cargo:rustc-env=LEASEWAY_PYSUMO_SHIM={}", py.display());
}

/// Compiles the shim into `out`, linked against `-l<lib>` found in (and at run time from)
/// `dir`. `-z defs`: every libsumo function the shim calls must be exported there.
fn build_shim(shim: &str, include: &Path, dir: &Path, lib: &str, out: &Path) {
    let cxx = std::env::var("CXX").unwrap_or_else(|_| "c++".into());
    let status = Command::new(&cxx)
        .args(["-std=c++17", "-O2", "-fPIC", "-shared", "-Wall"])
        .arg(format!("-I{}", include.display()))
        .arg(shim)
        .arg(format!("-L{}", dir.display()))
        .arg(format!("-l{lib}"))
        .arg(format!("-Wl,-rpath,{}", dir.display()))
        .args(["-Wl,-z,defs", "-ldl", "-o"])
        .arg(out)
        .status()
        .unwrap_or_else(|e| panic!("running {cxx}: {e} (install g++)"));
    assert!(
        status.success(),
        "{cxx} failed on {shim} against {lib} in {}",
        dir.display()
    );
}
