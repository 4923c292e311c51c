//! The C shim over libsumo's C++ API (`cpp/sumocpp_shim.cpp`, built by build.rs twice) and
//! the backend verbs on top of it. The handful of libsumo calls leaseway makes become C
//! functions: reading every vehicle costs a few C++ getter calls each instead of SWIG
//! building Python dicts.
//!
//! - [`Over::Cpp`]: linked against SUMO's C++ library (`libsumocpp.so` in the eclipse-sumo
//!   wheel), no Python at all: the libsumo-cpp backend.
//! - [`Over::Python`]: linked against the libsumo wheel's extension module `_libsumo.so`;
//!   loaded after Python imported it, it binds to that module's copy of SUMO (the loader
//!   does not open one file twice), so the libsumo backend reads the SUMO it drives
//!   through Python directly. [`ShimSumo::library`] says which file it is bound to.
//!
//! Each shim is loaded with `RTLD_LOCAL`, so the C++ SUMO and the Python libsumo's copy can
//! live in one process (the benchmark runs both) without binding to each other's symbols.

use leaseway_sumo::{
    lane_to_sumo, CollisionObs, FixedInfo, PersonObs, Speed, SumoError, SumoLaunch, VehicleObs,
};
use libloading::os::unix::{Library, RTLD_LOCAL, RTLD_NOW};
use std::ffi::{c_char, c_double, c_int, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

#[repr(C)]
struct LwVehicle {
    id: *const c_char,
    road: *const c_char,
    x: c_double,
    y: c_double,
    angle: c_double,
    speed: c_double,
    lane: c_int,
    signals: c_int,
}

#[repr(C)]
struct LwPerson {
    id: *const c_char,
    road: *const c_char,
    x: c_double,
    y: c_double,
    angle: c_double,
    speed: c_double,
}

#[repr(C)]
struct LwCollision {
    collider: *const c_char,
    victim: *const c_char,
    kind: *const c_char,
    lane: *const c_char,
}

/// The shim's functions (see cpp/sumocpp_shim.cpp for what each does).
struct Shim {
    _lib: Library,
    error: unsafe extern "C" fn() -> *const c_char,
    library: unsafe extern "C" fn(*mut *const c_char) -> c_int,
    start: unsafe extern "C" fn(c_int, *const *const c_char) -> c_int,
    step: unsafe extern "C" fn(*mut c_double) -> c_int,
    close: unsafe extern "C" fn() -> c_int,
    min_expected: unsafe extern "C" fn(*mut c_int) -> c_int,
    vehicles: unsafe extern "C" fn(*mut *const LwVehicle, *mut usize) -> c_int,
    vehicle_fixed: unsafe extern "C" fn(
        *const c_char,
        *mut *const c_char,
        *mut c_double,
        *mut c_double,
    ) -> c_int,
    persons: unsafe extern "C" fn(*mut *const LwPerson, *mut usize) -> c_int,
    route: unsafe extern "C" fn(*const c_char, *mut *const *const c_char, *mut usize) -> c_int,
    add_vehicle: unsafe extern "C" fn(
        *const c_char,
        *const c_char,
        *const c_char,
        *const c_char,
        *const c_char,
    ) -> c_int,
    set_speed: unsafe extern "C" fn(*const c_char, c_double) -> c_int,
    set_speed_mode: unsafe extern "C" fn(*const c_char, c_int) -> c_int,
    set_lane_change_mode: unsafe extern "C" fn(*const c_char, c_int) -> c_int,
    move_to_xy: unsafe extern "C" fn(
        *const c_char,
        *const c_char,
        c_int,
        c_double,
        c_double,
        c_double,
        c_int,
    ) -> c_int,
    collisions: unsafe extern "C" fn(*mut *const LwCollision, *mut usize) -> c_int,
}

impl Shim {
    fn load(path: &str) -> Result<Shim, SumoError> {
        // SAFETY: the shim's initialisers are libsumo's and the C++ runtime's, run once.
        let lib = unsafe { Library::open(Some(path), RTLD_NOW | RTLD_LOCAL) }.map_err(|e| {
            SumoError::Start(format!(
                "{path}: {e} (rebuild leaseway after scripts/setup.sh)"
            ))
        })?;
        macro_rules! sym {
            ($name:literal) => {
                // SAFETY: the types above are the shim's signatures.
                *unsafe { lib.get(concat!($name, "\0").as_bytes()) }
                    .map_err(|e| SumoError::Start(format!("{path}: {}: {e}", $name)))?
            };
        }
        Ok(Shim {
            error: sym!("lw_error"),
            library: sym!("lw_library"),
            start: sym!("lw_start"),
            step: sym!("lw_step"),
            close: sym!("lw_close"),
            min_expected: sym!("lw_min_expected"),
            vehicles: sym!("lw_vehicles"),
            vehicle_fixed: sym!("lw_vehicle_fixed"),
            persons: sym!("lw_persons"),
            route: sym!("lw_route"),
            add_vehicle: sym!("lw_add_vehicle"),
            set_speed: sym!("lw_set_speed"),
            set_speed_mode: sym!("lw_set_speed_mode"),
            set_lane_change_mode: sym!("lw_set_lane_change_mode"),
            move_to_xy: sym!("lw_move_to_xy"),
            collisions: sym!("lw_collisions"),
            _lib: lib,
        })
    }

    /// Maps a shim return code to a result, naming the command.
    fn check(&self, rc: c_int, command: impl FnOnce() -> String) -> Result<(), SumoError> {
        match rc {
            0 => Ok(()),
            _ => {
                // SAFETY: lw_error returns a NUL-terminated string the shim owns.
                let message = unsafe { text((self.error)()) };
                if rc == 2 {
                    Err(SumoError::Closed(format!("{}: {message}", command())))
                } else {
                    Err(SumoError::Refused {
                        command: command(),
                        message,
                    })
                }
            }
        }
    }
}

/// # Safety
/// `p` is a NUL-terminated string (or null).
unsafe fn text(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: as the caller promises.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// Which copy of SUMO a shim calls into.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Over {
    /// SUMO's C++ library, `libsumocpp.so`.
    Cpp,
    /// The Python libsumo module's `_libsumo.so` (import it first).
    Python,
}

fn shim(over: Over) -> Result<&'static Shim, SumoError> {
    static CPP: OnceLock<Result<Shim, SumoError>> = OnceLock::new();
    static PYTHON: OnceLock<Result<Shim, SumoError>> = OnceLock::new();
    let (cell, path) = match over {
        Over::Cpp => (&CPP, env!("LEASEWAY_SUMOCPP_SHIM")),
        Over::Python => (&PYTHON, env!("LEASEWAY_PYSUMO_SHIM")),
    };
    cell.get_or_init(|| Shim::load(path))
        .as_ref()
        .map_err(Clone::clone)
}

fn c(s: &str) -> Result<CString, SumoError> {
    CString::new(s).map_err(|_| SumoError::Refused {
        command: "argument".into(),
        message: format!("{s:?} contains a NUL byte"),
    })
}

/// A SUMO inside this process, reached through a shim: the backend verbs, each one or a
/// few libsumo C++ calls.
pub(crate) struct ShimSumo {
    shim: &'static Shim,
    fixed: FixedInfo,
}

impl ShimSumo {
    /// The shim over `over`'s SUMO, started or not (see [`ShimSumo::start`]).
    pub(crate) fn load(over: Over) -> Result<ShimSumo, SumoError> {
        Ok(ShimSumo {
            shim: shim(over)?,
            fixed: FixedInfo::default(),
        })
    }

    /// The shared object this shim's libsumo calls land in.
    pub(crate) fn library(&self) -> Result<PathBuf, SumoError> {
        let mut p = std::ptr::null();
        // SAFETY: out-pointer to a local; the path is the loader's, valid while loaded.
        let rc = unsafe { (self.shim.library)(&mut p) };
        self.shim.check(rc, || "dladdr".into())?;
        // SAFETY: the shim returned a valid string.
        Ok(PathBuf::from(unsafe { text(p) }))
    }

    /// Starts SUMO with the launch's options.
    pub(crate) fn start(&self, launch: &SumoLaunch, sumo_home: &Path) -> Result<(), SumoError> {
        // SAFETY: set before SUMO starts, which reads it; leaseway's threads do not write it.
        unsafe { std::env::set_var("SUMO_HOME", sumo_home) };
        let mut cmd = vec!["sumo".to_string()];
        cmd.extend(launch.args());
        let cmd: Vec<CString> = cmd.iter().map(|a| c(a)).collect::<Result<_, _>>()?;
        let argv: Vec<*const c_char> = cmd.iter().map(|a| a.as_ptr()).collect();
        // SAFETY: argv holds argc valid C strings that outlive the call.
        let rc = unsafe { (self.shim.start)(argv.len() as c_int, argv.as_ptr()) };
        self.shim
            .check(rc, || "libsumo start".into())
            .map_err(|e| SumoError::Start(e.to_string()))
    }

    fn fixed_of(&mut self, id: &str) -> Result<(String, f64, f64), SumoError> {
        if let Some(f) = self.fixed.get(id) {
            return Ok(f.clone());
        }
        let cid = c(id)?;
        let (mut vtype, mut length, mut width) = (std::ptr::null(), 0.0, 0.0);
        // SAFETY: out-pointers to locals; the vType string lives until the next call.
        let rc =
            unsafe { (self.shim.vehicle_fixed)(cid.as_ptr(), &mut vtype, &mut length, &mut width) };
        self.shim.check(rc, || format!("vehicle.getTypeID({id})"))?;
        // SAFETY: the shim returned a valid string.
        let f = (unsafe { text(vtype) }, length, width);
        self.fixed.insert(id, f.clone());
        Ok(f)
    }
}

impl Shim {
    /// Calls one of the shim's readers (`read` gets the out-pointers for the records and
    /// their count) and returns the records, valid until that reader is called again.
    fn listed<'a, T>(
        &self,
        command: impl FnOnce() -> String,
        read: impl FnOnce(*mut *const T, *mut usize) -> c_int,
    ) -> Result<&'a [T], SumoError> {
        let (mut p, mut n) = (std::ptr::null(), 0usize);
        self.check(read(&mut p, &mut n), command)?;
        Ok(if n == 0 {
            &[]
        } else {
            // SAFETY: a reader that succeeded points `p` at `n` records it owns.
            unsafe { std::slice::from_raw_parts(p, n) }
        })
    }
}

impl ShimSumo {
    pub(crate) fn step(&mut self) -> Result<f64, SumoError> {
        let mut t = 0.0;
        // SAFETY: out-pointer to a local.
        let rc = unsafe { (self.shim.step)(&mut t) };
        self.shim.check(rc, || "simulation.step".into())?;
        Ok(t)
    }

    pub(crate) fn vehicles(&mut self) -> Result<Vec<VehicleObs>, SumoError> {
        // (Valid through the loop: the vType read in it uses another of the shim's buffers.)
        let records: &[LwVehicle] = self.shim.listed(
            || "vehicle read".into(),
            // SAFETY: out-pointers the caller provides.
            |p, n| unsafe { (self.shim.vehicles)(p, n) },
        )?;
        let mut out = Vec::with_capacity(records.len());
        for v in records {
            // SAFETY: the records' strings are the shim's, valid as above.
            let id = unsafe { text(v.id) };
            let (vtype, length, width) = self.fixed_of(&id)?;
            out.push(VehicleObs {
                // SAFETY: as above.
                road: unsafe { text(v.road) },
                id,
                vtype,
                x: v.x,
                y: v.y,
                angle: v.angle,
                speed: v.speed,
                lane: v.lane,
                signals: v.signals,
                length,
                width,
            });
        }
        out.sort_by(|a, b| a.id.cmp(&b.id));
        self.fixed.forget_gone(&out);
        Ok(out)
    }

    pub(crate) fn persons(&mut self) -> Result<Vec<PersonObs>, SumoError> {
        let records: &[LwPerson] = self.shim.listed(
            || "person read".into(),
            // SAFETY: out-pointers the caller provides.
            |p, n| unsafe { (self.shim.persons)(p, n) },
        )?;
        let mut out: Vec<PersonObs> = records
            .iter()
            .map(|v| PersonObs {
                // SAFETY: as above.
                id: unsafe { text(v.id) },
                // SAFETY: as above.
                road: unsafe { text(v.road) },
                x: v.x,
                y: v.y,
                angle: v.angle,
                speed: v.speed,
            })
            .collect();
        out.sort_by(|a, b| a.id.cmp(&b.id));
        Ok(out)
    }

    pub(crate) fn route(&mut self, vehicle: &str) -> Result<Vec<String>, SumoError> {
        let id = c(vehicle)?;
        let edges: &[*const c_char] = self.shim.listed(
            || format!("vehicle.getRoute({vehicle})"),
            // SAFETY: a valid C string and out-pointers the caller provides.
            |p, n| unsafe { (self.shim.route)(id.as_ptr(), p, n) },
        )?;
        Ok(edges
            .iter()
            // SAFETY: as above.
            .map(|&e| unsafe { text(e) })
            .collect())
    }

    pub(crate) fn add_vehicle(
        &mut self,
        id: &str,
        route: &str,
        vtype: &str,
        depart_lane: &str,
        depart_speed: &str,
    ) -> Result<(), SumoError> {
        let a = [
            c(id)?,
            c(route)?,
            c(vtype)?,
            c(depart_lane)?,
            c(depart_speed)?,
        ];
        // SAFETY: valid C strings that outlive the call.
        let rc = unsafe {
            (self.shim.add_vehicle)(
                a[0].as_ptr(),
                a[1].as_ptr(),
                a[2].as_ptr(),
                a[3].as_ptr(),
                a[4].as_ptr(),
            )
        };
        self.shim.check(rc, || "vehicle.add".into())
    }

    pub(crate) fn set_speed(&mut self, vehicle: &str, speed: Speed) -> Result<(), SumoError> {
        let id = c(vehicle)?;
        // SAFETY: a valid C string.
        let rc = unsafe { (self.shim.set_speed)(id.as_ptr(), speed.to_sumo()) };
        self.shim
            .check(rc, || format!("vehicle.setSpeed({vehicle})"))
    }

    pub(crate) fn set_speed_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError> {
        let id = c(vehicle)?;
        // SAFETY: a valid C string.
        let rc = unsafe { (self.shim.set_speed_mode)(id.as_ptr(), mode) };
        self.shim
            .check(rc, || format!("vehicle.setSpeedMode({vehicle})"))
    }

    pub(crate) fn set_lane_change_mode(
        &mut self,
        vehicle: &str,
        mode: i32,
    ) -> Result<(), SumoError> {
        let id = c(vehicle)?;
        // SAFETY: a valid C string.
        let rc = unsafe { (self.shim.set_lane_change_mode)(id.as_ptr(), mode) };
        self.shim
            .check(rc, || format!("vehicle.setLaneChangeMode({vehicle})"))
    }

    pub(crate) fn move_to_xy(
        &mut self,
        vehicle: &str,
        lane: Option<(&str, i32)>,
        x: f64,
        y: f64,
        angle: f64,
        keep_route: i32,
    ) -> Result<(), SumoError> {
        let (edge, lane) = lane_to_sumo(lane);
        let (id, e) = (c(vehicle)?, c(edge)?);
        // SAFETY: valid C strings.
        let rc = unsafe {
            (self.shim.move_to_xy)(id.as_ptr(), e.as_ptr(), lane, x, y, angle, keep_route)
        };
        self.shim
            .check(rc, || format!("vehicle.moveToXY({vehicle})"))
    }

    pub(crate) fn collisions(&mut self) -> Result<Vec<CollisionObs>, SumoError> {
        let records: &[LwCollision] = self.shim.listed(
            || "simulation.getCollisions".into(),
            // SAFETY: out-pointers the caller provides.
            |p, n| unsafe { (self.shim.collisions)(p, n) },
        )?;
        let mut out: Vec<CollisionObs> = records
            .iter()
            .map(|r| {
                // SAFETY: as above.
                unsafe {
                    CollisionObs {
                        collider: text(r.collider),
                        victim: text(r.victim),
                        kind: text(r.kind),
                        lane: text(r.lane),
                    }
                }
            })
            .collect();
        out.sort();
        Ok(out)
    }

    pub(crate) fn min_expected(&mut self) -> Result<i32, SumoError> {
        let mut n = 0;
        // SAFETY: out-pointer to a local.
        let rc = unsafe { (self.shim.min_expected)(&mut n) };
        self.shim
            .check(rc, || "simulation.getMinExpectedNumber".into())?;
        Ok(n)
    }

    pub(crate) fn close(&mut self) -> Result<(), SumoError> {
        // SAFETY: no arguments.
        let rc = unsafe { (self.shim.close)() };
        self.shim.check(rc, || "simulation.close".into())
    }
}

/// The `SumoBackend` verbs that a backend holding a [`ShimSumo`] in `self.$field` passes
/// straight to it (all but name, step and close, which differ by who started SUMO).
macro_rules! shim_verbs {
    ($field:ident) => {
        fn vehicles(&mut self) -> Result<Vec<VehicleObs>, SumoError> {
            self.$field.vehicles()
        }
        fn persons(&mut self) -> Result<Vec<PersonObs>, SumoError> {
            self.$field.persons()
        }
        fn route(&mut self, vehicle: &str) -> Result<Vec<String>, SumoError> {
            self.$field.route(vehicle)
        }
        fn add_vehicle(
            &mut self,
            id: &str,
            route: &str,
            vtype: &str,
            depart_lane: &str,
            depart_speed: &str,
        ) -> Result<(), SumoError> {
            self.$field
                .add_vehicle(id, route, vtype, depart_lane, depart_speed)
        }
        fn set_speed(&mut self, vehicle: &str, speed: Speed) -> Result<(), SumoError> {
            self.$field.set_speed(vehicle, speed)
        }
        fn set_speed_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError> {
            self.$field.set_speed_mode(vehicle, mode)
        }
        fn set_lane_change_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError> {
            self.$field.set_lane_change_mode(vehicle, mode)
        }
        fn move_to_xy(
            &mut self,
            vehicle: &str,
            lane: Option<(&str, i32)>,
            x: f64,
            y: f64,
            angle: f64,
            keep_route: i32,
        ) -> Result<(), SumoError> {
            self.$field
                .move_to_xy(vehicle, lane, x, y, angle, keep_route)
        }
        fn collisions(&mut self) -> Result<Vec<CollisionObs>, SumoError> {
            self.$field.collisions()
        }
        fn min_expected(&mut self) -> Result<i32, SumoError> {
            self.$field.min_expected()
        }
    };
}
pub(crate) use shim_verbs;
