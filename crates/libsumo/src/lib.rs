//! SUMO in-process: the PyPI `libsumo` wheel (a CPython extension) driven through an
//! embedded interpreter. Same verbs as the TraCI backend, 30-60x cheaper per call.
//! Kept out of the workspace's default members: it needs the project virtualenv to build.
#![deny(missing_docs)]

use leaseway_sumo::launch::find_venv;
use leaseway_sumo::{CollisionObs, PersonObs, SumoBackend, SumoError, SumoLaunch, VehicleObs};
use pyo3::prelude::*;
use pyo3::types::PyList;
use pyo3::{intern, Py, PyAny};
use std::path::Path;

/// A running in-process SUMO. Only one per process (libsumo is a singleton).
pub struct LibsumoBackend {
    simulation: Py<PyAny>,
    vehicle: Py<PyAny>,
    person: Py<PyAny>,
    closed: bool,
}

fn py_err(what: &str) -> impl Fn(PyErr) -> SumoError + '_ {
    move |e: PyErr| {
        let msg = e.to_string();
        if msg.contains("FatalTraCIError") || msg.contains("connection") {
            SumoError::Closed(format!("{what}: {msg}"))
        } else {
            SumoError::Refused { command: what.to_string(), message: msg }
        }
    }
}

impl LibsumoBackend {
    /// Starts SUMO in this process with the launch's options.
    pub fn start(launch: &SumoLaunch, sumo_home: &Path) -> Result<LibsumoBackend, SumoError> {
        launch.check_files()?;
        let venv = find_venv()?;
        let site = std::fs::read_dir(venv.join("lib"))
            .map_err(|e| SumoError::Start(format!("{}: {e}", venv.join("lib").display())))?
            .filter_map(|d| d.ok())
            .map(|d| d.path().join("site-packages"))
            .find(|p| p.join("libsumo").is_dir())
            .ok_or_else(|| SumoError::Start(format!("no libsumo in {}: run scripts/setup.sh", venv.display())))?;
        // SAFETY: set before any thread of ours reads the environment (SUMO reads it at start).
        unsafe { std::env::set_var("SUMO_HOME", sumo_home) };
        Python::attach(|py| -> Result<LibsumoBackend, SumoError> {
            let sys = py.import("sys").map_err(py_err("import sys"))?;
            let path = sys.getattr("path").map_err(py_err("sys.path"))?;
            let path = path.cast::<PyList>().map_err(|e| SumoError::Start(format!("sys.path: {e}")))?;
            path.insert(0, site.display().to_string()).map_err(py_err("sys.path.insert"))?;
            let m = py.import("libsumo").map_err(|e| SumoError::Start(format!("import libsumo from {}: {e}", site.display())))?;
            let mut cmd = vec!["sumo".to_string()];
            cmd.extend(launch.args());
            m.call_method1("start", (cmd,)).map_err(|e| SumoError::Start(format!("libsumo.start: {e}")))?;
            let get = |n: &str| m.getattr(n).map(|x| x.unbind()).map_err(py_err("libsumo domain"));
            Ok(LibsumoBackend { simulation: get("simulation")?, vehicle: get("vehicle")?, person: get("person")?, closed: false })
        })
    }
}

impl SumoBackend for LibsumoBackend {
    fn name(&self) -> &'static str {
        "libsumo"
    }

    fn step(&mut self) -> Result<f64, SumoError> {
        Python::attach(|py| {
            let s = self.simulation.bind(py);
            s.call_method0(intern!(py, "step")).map_err(py_err("simulation.step"))?;
            s.call_method0(intern!(py, "getTime")).and_then(|t| t.extract()).map_err(py_err("simulation.getTime"))
        })
    }

    fn vehicles(&mut self) -> Result<Vec<VehicleObs>, SumoError> {
        Python::attach(|py| {
            let v = self.vehicle.bind(py);
            let mut ids: Vec<String> = v.call_method0(intern!(py, "getIDList")).and_then(|x| x.extract()).map_err(py_err("vehicle.getIDList"))?;
            ids.sort();
            let mut out = Vec::with_capacity(ids.len());
            for id in ids {
                let e = py_err("vehicle getter");
                let vtype: String = v.call_method1(intern!(py, "getTypeID"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                let (x, y): (f64, f64) = v.call_method1(intern!(py, "getPosition"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                let angle: f64 = v.call_method1(intern!(py, "getAngle"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                let speed: f64 = v.call_method1(intern!(py, "getSpeed"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                let road: String = v.call_method1(intern!(py, "getRoadID"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                let lane: i32 = v.call_method1(intern!(py, "getLaneIndex"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                let length: f64 = v.call_method1(intern!(py, "getLength"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                let width: f64 = v.call_method1(intern!(py, "getWidth"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                out.push(VehicleObs { id, vtype, x, y, angle, speed, road, lane, length, width });
            }
            Ok(out)
        })
    }

    fn persons(&mut self) -> Result<Vec<PersonObs>, SumoError> {
        Python::attach(|py| {
            let p = self.person.bind(py);
            let mut ids: Vec<String> = p.call_method0(intern!(py, "getIDList")).and_then(|x| x.extract()).map_err(py_err("person.getIDList"))?;
            ids.sort();
            let mut out = Vec::with_capacity(ids.len());
            for id in ids {
                let e = py_err("person getter");
                let (x, y): (f64, f64) = p.call_method1(intern!(py, "getPosition"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                let angle: f64 = p.call_method1(intern!(py, "getAngle"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                let speed: f64 = p.call_method1(intern!(py, "getSpeed"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                let road: String = p.call_method1(intern!(py, "getRoadID"), (&id,)).and_then(|x| x.extract()).map_err(&e)?;
                out.push(PersonObs { id, x, y, angle, speed, road });
            }
            Ok(out)
        })
    }

    fn route(&mut self, vehicle: &str) -> Result<Vec<String>, SumoError> {
        Python::attach(|py| self.vehicle.bind(py).call_method1(intern!(py, "getRoute"), (vehicle,)).and_then(|x| x.extract()).map_err(py_err("vehicle.getRoute")))
    }

    fn add_vehicle(&mut self, id: &str, route: &str, vtype: &str, depart_lane: &str, depart_speed: &str) -> Result<(), SumoError> {
        Python::attach(|py| {
            let kw = pyo3::types::PyDict::new(py);
            let e = py_err("vehicle.add");
            kw.set_item("typeID", vtype).map_err(&e)?;
            kw.set_item("depart", "now").map_err(&e)?;
            kw.set_item("departLane", depart_lane).map_err(&e)?;
            kw.set_item("departSpeed", depart_speed).map_err(&e)?;
            self.vehicle.bind(py).call_method("add", (id, route), Some(&kw)).map(|_| ()).map_err(&e)
        })
    }

    fn set_speed(&mut self, vehicle: &str, speed: f64) -> Result<(), SumoError> {
        Python::attach(|py| self.vehicle.bind(py).call_method1(intern!(py, "setSpeed"), (vehicle, speed)).map(|_| ()).map_err(py_err(&format!("vehicle.setSpeed({vehicle})"))))
    }

    fn set_speed_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError> {
        Python::attach(|py| self.vehicle.bind(py).call_method1(intern!(py, "setSpeedMode"), (vehicle, mode)).map(|_| ()).map_err(py_err(&format!("vehicle.setSpeedMode({vehicle})"))))
    }

    fn move_to_xy(&mut self, vehicle: &str, edge: &str, lane: i32, x: f64, y: f64, angle: f64, keep_route: i32) -> Result<(), SumoError> {
        Python::attach(|py| {
            self.vehicle
                .bind(py)
                .call_method1(intern!(py, "moveToXY"), (vehicle, edge, lane, x, y, angle, keep_route))
                .map(|_| ())
                .map_err(py_err(&format!("vehicle.moveToXY({vehicle})")))
        })
    }

    fn collisions(&mut self) -> Result<Vec<CollisionObs>, SumoError> {
        Python::attach(|py| {
            let e = py_err("simulation.getCollisions");
            let cs = self.simulation.bind(py).call_method0(intern!(py, "getCollisions")).map_err(&e)?;
            let mut out = Vec::new();
            for c in cs.try_iter().map_err(&e)? {
                let c = c.map_err(&e)?;
                let s = |n: &str| c.getattr(n).and_then(|x| x.extract::<String>()).map_err(&e);
                out.push(CollisionObs { collider: s("collider")?, victim: s("victim")?, kind: s("type")?, lane: s("lane")? });
            }
            out.sort();
            Ok(out)
        })
    }

    fn min_expected(&mut self) -> Result<i32, SumoError> {
        Python::attach(|py| self.simulation.bind(py).call_method0(intern!(py, "getMinExpectedNumber")).and_then(|x| x.extract()).map_err(py_err("simulation.getMinExpectedNumber")))
    }

    fn close(&mut self) -> Result<(), SumoError> {
        if self.closed {
            return Ok(());
        }
        self.closed = true;
        Python::attach(|py| self.simulation.bind(py).call_method0(intern!(py, "close")).map(|_| ()).map_err(py_err("simulation.close")))
    }
}

impl Drop for LibsumoBackend {
    fn drop(&mut self) {
        let _ = self.close();
    }
}
