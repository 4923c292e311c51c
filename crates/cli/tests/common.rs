//! Helpers for the end-to-end tests: run the real `leaseway` binary on a real SUMO and a
//! real etcd (started by leaseway itself), read its report.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Output;

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub fn scenario(name: &str) -> PathBuf {
    repo().join("scenarios").join(format!("{name}.toml"))
}

/// A fresh directory for this test's outputs, `leaseway-e2e-{tag}-{pid}` under the system's
/// temporary directory. It is kept after the test, to be read when one fails; those of
/// earlier test processes that have ended are removed here, so one run's worth stays.
pub fn tmp(tag: &str) -> PathBuf {
    let prefix = format!("leaseway-e2e-{tag}-");
    let base = std::env::temp_dir();
    for e in std::fs::read_dir(&base).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let pid = name
            .strip_prefix(&prefix)
            .and_then(|p| p.parse::<u32>().ok());
        if pid.is_some_and(|p| p != std::process::id() && !process_alive(p)) {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
    let d = base.join(format!("{prefix}{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Whether process `pid` still runs (Linux's /proc; elsewhere taken to, so nothing of it
/// is removed).
fn process_alive(pid: u32) -> bool {
    let proc = std::path::Path::new("/proc");
    !proc.is_dir() || proc.join(pid.to_string()).exists()
}

pub fn leaseway(args: &[&str]) -> Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_leaseway"))
        .args(args)
        .current_dir(repo())
        .output()
        .expect("leaseway runs")
}

/// The real `leaseway` binary started with `args`, its output piped, not waited for.
pub fn spawn_leaseway(args: &[&str]) -> std::process::Child {
    std::process::Command::new(env!("CARGO_BIN_EXE_leaseway"))
        .args(args)
        .current_dir(repo())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("leaseway starts")
}

/// Waits (up to two minutes) until city-60's grid-lease run has committed a lease to the
/// etcd at `urls` (it is under way); that lease's key and value.
pub fn first_lease(urls: &[String]) -> leaseway_store::KeyValue {
    use leaseway_store::Kv;
    let kv =
        leaseway_store::EtcdKv::connect(leaseway_store::shared_runtime().unwrap(), urls).unwrap();
    (0..6000)
        .find_map(|_| {
            let (kvs, _) = kv
                .get_prefix("/leaseway/city-60/lease-grid/lease/")
                .unwrap();
            kvs.into_iter().next().or_else(|| {
                std::thread::sleep(std::time::Duration::from_millis(20));
                None
            })
        })
        .expect("the run never committed a lease")
}

pub fn report(dir: &std::path::Path) -> serde_json::Value {
    let f = dir.join("report.json");
    serde_json::from_str(
        &std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display())),
    )
    .unwrap()
}

pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The report without what legitimately differs between runs (wall time, latencies,
/// which backend drove SUMO).
pub fn comparable(mut v: serde_json::Value) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        if let Some(o) = v.as_object_mut() {
            for k in [
                "wall_seconds",
                "backend",
                "latency_ms",
                "store",
                "ms_per_car_frame",
            ] {
                o.remove(k);
            }
            for (_, x) in o.iter_mut() {
                strip(x);
            }
        }
    }
    strip(&mut v);
    v
}

/// The SVG at `svg` rendered (resvg, the machine's fonts); fails unless it shows
/// something (more than 1% of it differs from its background).
pub fn assert_renders(svg: &std::path::Path) -> leaseway_picture::Raster {
    let text = std::fs::read_to_string(svg).unwrap();
    let raster = leaseway_picture::render(&text)
        .unwrap_or_else(|e| panic!("{} does not render: {e}", svg.display()));
    let drawn = raster.drawn_share();
    assert!(drawn > 0.01, "{}: only {drawn} of it drawn", svg.display());
    raster
}

/// The share of an image's pixels that differ from its corner pixel (its background).
pub fn drawn_share(img: &image::RgbaImage) -> f64 {
    let corner = img.get_pixel(0, 0);
    img.pixels().filter(|p| *p != corner).count() as f64 / (img.width() * img.height()) as f64
}

/// Checks that the SVG at `svg` renders to a picture that shows something, and that the
/// PNG written beside it is that picture: a PNG of the SVG's size, as much drawn.
pub fn assert_pictured(svg: &std::path::Path) {
    let raster = assert_renders(svg);
    let png_path = svg.with_extension("png");
    let png = image::open(&png_path)
        .unwrap_or_else(|e| panic!("{}: {e}", png_path.display()))
        .to_rgba8();
    assert_eq!((png.width(), png.height()), (raster.width, raster.height));
    let (png_drawn, drawn) = (drawn_share(&png), raster.drawn_share());
    assert!((png_drawn - drawn).abs() < 1e-9, "{png_drawn} vs {drawn}");
}

/// Opens the page at `html` in headless Chromium (Debian's `chromium`, which
/// scripts/test.sh installs): its text as Chromium has it (the DOM after loading) and a
/// screenshot of it.
pub fn open_in_chromium(html: &std::path::Path) -> (String, image::RgbaImage) {
    let dir = html.with_extension("chromium");
    std::fs::create_dir_all(&dir).unwrap();
    let shot = dir.join("page.png");
    let url = format!("file://{}", html.canonicalize().unwrap().display());
    let chromium = |extra: &[&str]| {
        let o = std::process::Command::new("chromium")
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--hide-scrollbars",
            ])
            .arg(format!("--user-data-dir={}", dir.join("profile").display()))
            .args(extra)
            .arg(&url)
            .output()
            .unwrap_or_else(|e| panic!("chromium: {e} (scripts/test.sh installs it)"));
        assert!(o.status.success(), "chromium {extra:?}: {}", text(&o));
        o
    };
    let dom = String::from_utf8_lossy(&chromium(&["--dump-dom"]).stdout).into_owned();
    chromium(&[
        &format!("--screenshot={}", shot.display()),
        "--window-size=1280,1600",
    ]);
    let img = image::open(&shot)
        .unwrap_or_else(|e| panic!("{}: {e}", shot.display()))
        .to_rgba8();
    (dom, img)
}

/// A CA, a server and a client certificate made by the project's script in `d/certs`.
pub fn certificates(d: &std::path::Path) -> std::path::PathBuf {
    let certs = d.join("certs");
    let made = std::process::Command::new("bash")
        .arg(repo().join("scripts/etcd-certs.sh"))
        .arg(&certs)
        .output()
        .unwrap();
    assert!(made.status.success(), "{}", text(&made));
    certs
}
