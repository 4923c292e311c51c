//! SUMO in-process: the PyPI `libsumo` wheel (a CPython extension) driven through an
//! embedded interpreter. Same verbs as the TraCI backend, 30-60x cheaper per call.
//! Python starts, steps and closes that SUMO; every vehicle and person is read, and each
//! command given, through the C++ functions the same extension module exports (`shim.rs`,
//! built over `_libsumo.so`), not through SWIG, whose Python dicts and subscriptions cost as
//! much as SUMO's own step.
//! Kept out of the workspace's default members: it needs the project virtualenv to build.
//! [`LibsumoCppBackend`] drives SUMO's C++ library directly, without Python.
#![deny(missing_docs)]

mod cpp;
mod shim;
pub use cpp::LibsumoCppBackend;

use leaseway_sumo::launch::find_venv;
use leaseway_sumo::{
    CollisionObs, PersonObs, Speed, SumoBackend, SumoError, SumoLaunch, VehicleObs,
};
use pyo3::prelude::*;
use pyo3::types::PyList;
use pyo3::{intern, Py, PyAny};
use shim::{Over, ShimSumo};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// A running in-process SUMO. Only one per process (libsumo is a singleton).
pub struct LibsumoBackend {
    simulation: Py<PyAny>,
    closed: bool,
    /// The same SUMO, read and commanded through the module's C++ functions.
    sumo: ShimSumo,
}

fn py_err(what: &str) -> impl Fn(PyErr) -> SumoError + '_ {
    move |e: PyErr| {
        let msg = e.to_string();
        if msg.contains("FatalTraCIError") || msg.contains("connection") {
            SumoError::Closed(format!("{what}: {msg}"))
        } else {
            SumoError::Refused {
                command: what.to_string(),
                message: msg,
            }
        }
    }
}

impl LibsumoBackend {
    /// Starts SUMO in this process with the launch's options.
    pub fn start(launch: &SumoLaunch, sumo_home: &Path) -> Result<LibsumoBackend, SumoError> {
        launch.check_files()?;
        // SAFETY: set before any thread of ours reads the environment (SUMO reads it at start).
        unsafe { std::env::set_var("SUMO_HOME", sumo_home) };
        // libsumo's import pulls in numpy, whose OpenBLAS would otherwise start a spinning
        // thread per core that competes with the simulation for the CPU.
        if std::env::var_os("OPENBLAS_NUM_THREADS").is_none() {
            // SAFETY: as above, before the interpreter starts.
            unsafe { std::env::set_var("OPENBLAS_NUM_THREADS", "1") };
        }
        Python::attach(|py| -> Result<LibsumoBackend, SumoError> {
            let (m, module) = import_libsumo(py)?;
            let sumo = shim_bound_to(&module)?;
            let mut cmd = vec!["sumo".to_string()];
            cmd.extend(launch.args());
            m.call_method1("start", (cmd,))
                .map_err(|e| SumoError::Start(format!("libsumo.start: {e}")))?;
            let get = |n: &str| {
                m.getattr(n)
                    .map(|x| x.unbind())
                    .map_err(py_err("libsumo domain"))
            };
            Ok(LibsumoBackend {
                simulation: get("simulation")?,
                closed: false,
                sumo,
            })
        })
    }
}

/// Imports the project virtualenv's libsumo into the embedded interpreter: the module, and
/// the file of its extension (`_libsumo.so`).
fn import_libsumo(py: Python<'_>) -> Result<(Bound<'_, PyModule>, PathBuf), SumoError> {
    let venv = find_venv()?;
    let site = std::fs::read_dir(venv.join("lib"))
        .map_err(|e| SumoError::Start(format!("{}: {e}", venv.join("lib").display())))?
        .filter_map(|d| d.ok())
        .map(|d| d.path().join("site-packages"))
        .find(|p| p.join("libsumo").is_dir())
        .ok_or_else(|| {
            SumoError::Start(format!(
                "no libsumo in {}: run scripts/setup.sh",
                venv.display()
            ))
        })?;
    let sys = py.import("sys").map_err(py_err("import sys"))?;
    let path = sys.getattr("path").map_err(py_err("sys.path"))?;
    let path = path
        .cast::<PyList>()
        .map_err(|e| SumoError::Start(format!("sys.path: {e}")))?;
    let site_s = site.display().to_string();
    // (Once: the bench starts SUMO many times in one process.)
    if !path.contains(&site_s).map_err(py_err("sys.path"))? {
        path.insert(0, &site_s).map_err(py_err("sys.path.insert"))?;
    }
    let m = py
        .import("libsumo")
        .map_err(|e| SumoError::Start(format!("import libsumo from {}: {e}", site.display())))?;
    let file: String = sys
        .getattr("modules")
        .and_then(|m| m.get_item("libsumo._libsumo"))
        .and_then(|m| m.getattr("__file__"))
        .and_then(|f| f.extract())
        .map_err(|e| SumoError::Start(format!("libsumo._libsumo.__file__: {e}")))?;
    Ok((m, PathBuf::from(file)))
}

/// The shim over the Python module's copy of SUMO (imported, so the loader binds the shim
/// to it), checked to be bound to `module` itself: were the venv reinstalled after leaseway
/// was built, the shim would load a second, unstarted copy from its build-time path.
fn shim_bound_to(module: &Path) -> Result<ShimSumo, SumoError> {
    let shim = ShimSumo::load(Over::Python)?;
    let bound = shim.library()?;
    let id = |p: &Path| {
        std::fs::metadata(p)
            .map(|m| (m.dev(), m.ino()))
            .map_err(|e| SumoError::Start(format!("{}: {e}", p.display())))
    };
    if id(&bound)? != id(module)? {
        return Err(SumoError::Start(format!(
            "leaseway's libsumo shim is bound to {}, not to the {} Python imported: \
             rebuild leaseway (cargo build --release -p leaseway --features libsumo)",
            bound.display(),
            module.display()
        )));
    }
    Ok(shim)
}

impl SumoBackend for LibsumoBackend {
    fn name(&self) -> &'static str {
        "libsumo"
    }

    fn step(&mut self) -> Result<f64, SumoError> {
        Python::attach(|py| {
            let s = self.simulation.bind(py);
            s.call_method0(intern!(py, "step"))
                .map_err(py_err("simulation.step"))?;
            s.call_method0(intern!(py, "getTime"))
                .and_then(|t| t.extract())
                .map_err(py_err("simulation.getTime"))
        })
    }

    shim::shim_verbs!(sumo);

    fn close(&mut self) -> Result<(), SumoError> {
        if self.closed {
            return Ok(());
        }
        self.closed = true;
        Python::attach(|py| {
            self.simulation
                .bind(py)
                .call_method0(intern!(py, "close"))
                .map(|_| ())
                .map_err(py_err("simulation.close"))
        })
    }
}

impl Drop for LibsumoBackend {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shim_is_refused_unless_bound_to_the_module_python_imported() {
        let module = Python::attach(|py| import_libsumo(py).map(|(_, f)| f)).unwrap();
        let bound = shim_bound_to(&module)
            .and_then(|r| r.library())
            .expect("the shim over _libsumo.so loads, bound to the imported module");
        assert!(
            bound.ends_with("libsumo/_libsumo.so"),
            "bound to {}",
            bound.display()
        );
        let other = std::env::current_exe().unwrap();
        match shim_bound_to(&other) {
            Err(SumoError::Start(m)) => {
                assert!(m.contains("rebuild leaseway"), "{m}");
                assert!(m.contains(&other.display().to_string()), "{m}");
            }
            Err(e) => panic!("wrong error: {e}"),
            Ok(_) => panic!("a shim bound to another file was accepted"),
        }
    }
}
