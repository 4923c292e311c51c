//! SUMO in-process: the PyPI `libsumo` wheel (a CPython extension) driven through an
//! embedded interpreter. Same verbs as the TraCI backend, 30-60x cheaper per call.
//! Kept out of the workspace's default members: it needs the project virtualenv to build.
//! [`LibsumoCppBackend`] drives SUMO's C++ library directly, without Python.
#![deny(missing_docs)]

mod cpp;
pub use cpp::LibsumoCppBackend;

use leaseway_sumo::launch::find_venv;
use leaseway_sumo::{
    CollisionObs, FixedInfo, PersonObs, SumoBackend, SumoError, SumoLaunch, VehicleObs,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use pyo3::{intern, Py, PyAny};
use std::path::Path;

use leaseway_sumo::traci::var;

/// A running in-process SUMO. Only one per process (libsumo is a singleton).
pub struct LibsumoBackend {
    simulation: Py<PyAny>,
    vehicle: Py<PyAny>,
    person: Py<PyAny>,
    closed: bool,
    /// Each vehicle's vType, length and width, read once.
    fixed: FixedInfo,
    /// Whether vehicles (persons) have been read: subscriptions start with the first read,
    /// so that SUMO stepping alone, the benchmark's baseline, computes none.
    reading_vehicles: bool,
    reading_persons: bool,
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
        // SAFETY: set before any thread of ours reads the environment (SUMO reads it at start).
        unsafe { std::env::set_var("SUMO_HOME", sumo_home) };
        // libsumo's import pulls in numpy, whose OpenBLAS would otherwise start a spinning
        // thread per core that competes with the simulation for the CPU.
        if std::env::var_os("OPENBLAS_NUM_THREADS").is_none() {
            // SAFETY: as above, before the interpreter starts.
            unsafe { std::env::set_var("OPENBLAS_NUM_THREADS", "1") };
        }
        Python::attach(|py| -> Result<LibsumoBackend, SumoError> {
            let sys = py.import("sys").map_err(py_err("import sys"))?;
            let path = sys.getattr("path").map_err(py_err("sys.path"))?;
            let path = path
                .cast::<PyList>()
                .map_err(|e| SumoError::Start(format!("sys.path: {e}")))?;
            path.insert(0, site.display().to_string())
                .map_err(py_err("sys.path.insert"))?;
            let m = py.import("libsumo").map_err(|e| {
                SumoError::Start(format!("import libsumo from {}: {e}", site.display()))
            })?;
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
                vehicle: get("vehicle")?,
                person: get("person")?,
                closed: false,
                fixed: FixedInfo::default(),
                reading_vehicles: false,
                reading_persons: false,
            })
        })
    }
}

/// Subscribes `vars` of every object that `source.list()` names in `domain`.
fn subscribe<'py>(
    domain: &Bound<'py, PyAny>,
    source: &Bound<'py, PyAny>,
    list: &Bound<'py, pyo3::types::PyString>,
    vars: &[u8],
) -> Result<(), SumoError> {
    let e = py_err("subscribe");
    let py = domain.py();
    let vars = PyList::new(py, vars).map_err(&e)?;
    for id in source
        .call_method0(list)
        .map_err(&e)?
        .try_iter()
        .map_err(&e)?
    {
        domain
            .call_method1(intern!(py, "subscribe"), (id.map_err(&e)?, &vars))
            .map_err(&e)?;
    }
    Ok(())
}

/// Every object of a libsumo domain's subscription results, built by `make` from its id
/// and a getter of its subscribed variables.
fn subscribed<'py, T>(
    domain: &Bound<'py, PyAny>,
    mut make: impl FnMut(
        String,
        &dyn Fn(u8) -> Result<Bound<'py, PyAny>, SumoError>,
    ) -> Result<T, SumoError>,
) -> Result<Vec<T>, SumoError> {
    let py = domain.py();
    let e = py_err("getAllSubscriptionResults");
    let all = domain
        .call_method0(intern!(py, "getAllSubscriptionResults"))
        .map_err(&e)?;
    let all = all
        .cast_into::<PyDict>()
        .map_err(|x| SumoError::Protocol(format!("subscription results: {x}")))?;
    let mut out = Vec::with_capacity(all.len());
    for (k, v) in all.iter() {
        let id: String = k.extract().map_err(&e)?;
        let v = v
            .cast_into::<PyDict>()
            .map_err(|x| SumoError::Protocol(format!("subscription of {id}: {x}")))?;
        let get = |var: u8| {
            v.get_item(var)
                .map_err(&e)?
                .ok_or_else(|| SumoError::Protocol(format!("{id}: variable 0x{var:02x} missing")))
        };
        out.push(make(id.clone(), &get)?);
    }
    Ok(out)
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
            // Subscribe what departed, so `vehicles`/`persons` read everything in one call.
            if self.reading_vehicles {
                subscribe(
                    self.vehicle.bind(py),
                    s,
                    intern!(py, "getDepartedIDList"),
                    &var::VEHICLE_MOVING,
                )?;
            }
            if self.reading_persons {
                subscribe(
                    self.person.bind(py),
                    s,
                    intern!(py, "getDepartedPersonIDList"),
                    &var::PERSON,
                )?;
            }
            s.call_method0(intern!(py, "getTime"))
                .and_then(|t| t.extract())
                .map_err(py_err("simulation.getTime"))
        })
    }

    fn vehicles(&mut self) -> Result<Vec<VehicleObs>, SumoError> {
        // One call for every subscribed vehicle (subscribed on departure, in `step`).
        Python::attach(|py| {
            let e = py_err("vehicle subscription");
            let vehicle = self.vehicle.bind(py);
            if !std::mem::replace(&mut self.reading_vehicles, true) {
                subscribe(
                    vehicle,
                    vehicle,
                    intern!(py, "getIDList"),
                    &var::VEHICLE_MOVING,
                )?;
            }
            let fixed = &mut self.fixed;
            let mut out = subscribed(vehicle, |id, get| {
                let (x, y): (f64, f64) = get(var::POSITION)?.extract().map_err(&e)?;
                let (vtype, length, width) = match fixed.get(&id) {
                    Some(f) => f.clone(),
                    None => {
                        let ask = |m: &str| {
                            vehicle
                                .call_method1(m, (id.as_str(),))
                                .map_err(py_err("vehicle.get*"))
                        };
                        let f: (String, f64, f64) = (
                            ask("getTypeID")?.extract().map_err(&e)?,
                            ask("getLength")?.extract().map_err(&e)?,
                            ask("getWidth")?.extract().map_err(&e)?,
                        );
                        fixed.insert(&id, f.clone());
                        f
                    }
                };
                Ok(VehicleObs {
                    vtype,
                    x,
                    y,
                    angle: get(var::ANGLE)?.extract().map_err(&e)?,
                    speed: get(var::SPEED)?.extract().map_err(&e)?,
                    road: get(var::ROAD_ID)?.extract().map_err(&e)?,
                    lane: get(var::LANE_INDEX)?.extract().map_err(&e)?,
                    length,
                    width,
                    id,
                })
            })?;
            out.sort_by(|a, b| a.id.cmp(&b.id));
            self.fixed.forget_gone(&out);
            Ok(out)
        })
    }

    fn persons(&mut self) -> Result<Vec<PersonObs>, SumoError> {
        Python::attach(|py| {
            let e = py_err("person subscription");
            let person = self.person.bind(py);
            if !std::mem::replace(&mut self.reading_persons, true) {
                subscribe(person, person, intern!(py, "getIDList"), &var::PERSON)?;
            }
            let mut out = subscribed(person, |id, get| {
                let (x, y): (f64, f64) = get(var::POSITION)?.extract().map_err(&e)?;
                Ok(PersonObs {
                    x,
                    y,
                    angle: get(var::ANGLE)?.extract().map_err(&e)?,
                    speed: get(var::SPEED)?.extract().map_err(&e)?,
                    road: get(var::ROAD_ID)?.extract().map_err(&e)?,
                    id,
                })
            })?;
            out.sort_by(|a, b| a.id.cmp(&b.id));
            Ok(out)
        })
    }

    fn route(&mut self, vehicle: &str) -> Result<Vec<String>, SumoError> {
        Python::attach(|py| {
            self.vehicle
                .bind(py)
                .call_method1(intern!(py, "getRoute"), (vehicle,))
                .and_then(|x| x.extract())
                .map_err(py_err("vehicle.getRoute"))
        })
    }

    fn add_vehicle(
        &mut self,
        id: &str,
        route: &str,
        vtype: &str,
        depart_lane: &str,
        depart_speed: &str,
    ) -> Result<(), SumoError> {
        Python::attach(|py| {
            let kw = pyo3::types::PyDict::new(py);
            let e = py_err("vehicle.add");
            kw.set_item("typeID", vtype).map_err(&e)?;
            kw.set_item("depart", "now").map_err(&e)?;
            kw.set_item("departLane", depart_lane).map_err(&e)?;
            kw.set_item("departSpeed", depart_speed).map_err(&e)?;
            self.vehicle
                .bind(py)
                .call_method("add", (id, route), Some(&kw))
                .map(|_| ())
                .map_err(&e)
        })
    }

    fn set_speed(&mut self, vehicle: &str, speed: f64) -> Result<(), SumoError> {
        Python::attach(|py| {
            self.vehicle
                .bind(py)
                .call_method1(intern!(py, "setSpeed"), (vehicle, speed))
                .map(|_| ())
                .map_err(py_err(&format!("vehicle.setSpeed({vehicle})")))
        })
    }

    fn set_speed_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError> {
        Python::attach(|py| {
            self.vehicle
                .bind(py)
                .call_method1(intern!(py, "setSpeedMode"), (vehicle, mode))
                .map(|_| ())
                .map_err(py_err(&format!("vehicle.setSpeedMode({vehicle})")))
        })
    }

    fn set_lane_change_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError> {
        Python::attach(|py| {
            self.vehicle
                .bind(py)
                .call_method1(intern!(py, "setLaneChangeMode"), (vehicle, mode))
                .map(|_| ())
                .map_err(py_err(&format!("vehicle.setLaneChangeMode({vehicle})")))
        })
    }

    fn move_to_xy(
        &mut self,
        vehicle: &str,
        edge: &str,
        lane: i32,
        x: f64,
        y: f64,
        angle: f64,
        keep_route: i32,
    ) -> Result<(), SumoError> {
        Python::attach(|py| {
            self.vehicle
                .bind(py)
                .call_method1(
                    intern!(py, "moveToXY"),
                    (vehicle, edge, lane, x, y, angle, keep_route),
                )
                .map(|_| ())
                .map_err(py_err(&format!("vehicle.moveToXY({vehicle})")))
        })
    }

    fn collisions(&mut self) -> Result<Vec<CollisionObs>, SumoError> {
        Python::attach(|py| {
            let e = py_err("simulation.getCollisions");
            let cs = self
                .simulation
                .bind(py)
                .call_method0(intern!(py, "getCollisions"))
                .map_err(&e)?;
            let mut out = Vec::new();
            for c in cs.try_iter().map_err(&e)? {
                let c = c.map_err(&e)?;
                let s = |n: &str| c.getattr(n).and_then(|x| x.extract::<String>()).map_err(&e);
                out.push(CollisionObs {
                    collider: s("collider")?,
                    victim: s("victim")?,
                    kind: s("type")?,
                    lane: s("lane")?,
                });
            }
            out.sort();
            Ok(out)
        })
    }

    fn min_expected(&mut self) -> Result<i32, SumoError> {
        Python::attach(|py| {
            self.simulation
                .bind(py)
                .call_method0(intern!(py, "getMinExpectedNumber"))
                .and_then(|x| x.extract())
                .map_err(py_err("simulation.getMinExpectedNumber"))
        })
    }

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
