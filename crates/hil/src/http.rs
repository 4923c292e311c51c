//! Just enough HTTP/1.1 for the QCar service: one request per connection
//! (`Connection: close`), bodies sized by `Content-Length`. Small on purpose: every
//! timeout and every malformed answer is ours to report precisely.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Why a request failed before an answer was read.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum HttpError {
    /// Could not connect, send or read in time.
    #[error("{0}")]
    Io(String),
    /// The bytes are not an HTTP response.
    #[error("not an HTTP response: {0}")]
    Malformed(String),
}

impl HttpError {
    /// What went wrong, without the kind.
    pub fn detail(&self) -> &str {
        match self {
            HttpError::Io(m) | HttpError::Malformed(m) => m,
        }
    }
}

impl From<&str> for HttpError {
    fn from(s: &str) -> Self {
        HttpError::Malformed(s.to_string())
    }
}

impl From<String> for HttpError {
    fn from(s: String) -> Self {
        HttpError::Malformed(s)
    }
}

/// An answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    /// Status code.
    pub status: u16,
    /// Body.
    pub body: Vec<u8>,
    /// Bytes sent and received on the wire.
    pub wire: (u64, u64),
}

/// The largest answer read, bytes (the lab's answers are a few hundred).
pub const MAX_ANSWER: usize = 1 << 20;

/// Reads to the end of the stream, by `deadline`, at most `limit` bytes.
fn read_bounded(
    s: &mut TcpStream,
    deadline: std::time::Instant,
    limit: usize,
) -> Result<Vec<u8>, String> {
    let mut raw = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        if left.is_zero() {
            return Err(format!(
                "no whole answer within the timeout ({} bytes so far)",
                raw.len()
            ));
        }
        s.set_read_timeout(Some(left)).map_err(|e| e.to_string())?;
        match s.read(&mut buf) {
            Ok(0) => return Ok(raw),
            Ok(n) => {
                if raw.len() + n > limit {
                    return Err(format!("answer longer than {limit} bytes"));
                }
                raw.extend_from_slice(&buf[..n]);
            }
            // (A read that timed out: the deadline above says so, with what came.)
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::Interrupted
                        | std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => return Err(e.to_string()),
        }
    }
}

/// `METHOD path` to `host:port`, with a body (POST) or not, the whole exchange within
/// `timeout`; an answer over [`MAX_ANSWER`] bytes is refused.
pub fn request(
    addr: &str,
    method: &str,
    path: &str,
    body: Option<&[u8]>,
    timeout: Duration,
) -> Result<Response, HttpError> {
    // One deadline for the whole request: a car that answers a byte at a time must not
    // hold the control period (each read's own timeout would restart with every byte).
    let started = std::time::Instant::now();
    let io = |e: std::io::Error| HttpError::Io(format!("{method} http://{addr}{path}: {e}"));
    let target: SocketAddr = addr
        .to_socket_addrs()
        .map_err(io)?
        .next()
        .ok_or_else(|| HttpError::Io(format!("{addr}: no address")))?;
    let mut s = TcpStream::connect_timeout(&target, timeout).map_err(io)?;
    s.set_read_timeout(Some(timeout)).map_err(io)?;
    s.set_write_timeout(Some(timeout)).map_err(io)?;
    s.set_nodelay(true).map_err(io)?;
    let body = body.unwrap_or_default();
    let head = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n", body.len());
    s.write_all(head.as_bytes()).map_err(io)?;
    s.write_all(body).map_err(io)?;
    let raw = read_bounded(&mut s, started + timeout, MAX_ANSWER)
        .map_err(|e| HttpError::Io(format!("{method} http://{addr}{path}: {e}")))?;
    let sent = (head.len() + body.len()) as u64;
    let (status, _, body) = parse(&raw, true).map_err(|why| {
        HttpError::Malformed(format!("{method} http://{addr}{path}: {}", why.detail()))
    })?;
    Ok(Response {
        status,
        body,
        wire: (sent, raw.len() as u64),
    })
}

/// Splits a message into (status or 0, first line, body). `response`: parse a status line.
fn parse(raw: &[u8], response: bool) -> Result<(u16, String, Vec<u8>), HttpError> {
    let end = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .ok_or("no end of headers")?;
    let head = std::str::from_utf8(&raw[..end]).map_err(|_| "headers are not UTF-8")?;
    let mut lines = head.split("\r\n");
    let first = lines.next().unwrap_or_default().to_string();
    let mut len: Option<usize> = None;
    for l in lines {
        if let Some((k, v)) = l.split_once(':') {
            if k.trim().eq_ignore_ascii_case("content-length") {
                len = Some(
                    v.trim()
                        .parse()
                        .map_err(|_| format!("bad Content-Length {v:?}"))?,
                );
            }
        }
    }
    let rest = &raw[end + 4..];
    let body = match len {
        Some(n) if rest.len() < n => {
            return Err(format!("body cut short: {} of {n} bytes", rest.len()).into())
        }
        Some(n) => rest[..n].to_vec(),
        None => rest.to_vec(),
    };
    let status = if response {
        let mut parts = first.split_whitespace();
        match (parts.next(), parts.next()) {
            (Some(v), Some(code)) if v.starts_with("HTTP/1.") => code
                .parse()
                .map_err(|_| format!("bad status line {first:?}"))?,
            _ => return Err(format!("bad status line {first:?}").into()),
        }
    } else {
        0
    };
    Ok((status, first, body))
}

/// A request as a handler sees it.
#[derive(Debug, Clone)]
pub struct Incoming {
    /// `GET`, `POST`, ...
    pub method: String,
    /// Path and query.
    pub path: String,
    /// Body.
    pub body: Vec<u8>,
}

/// The handler of a server: (status, JSON body).
pub type Handler = Arc<dyn Fn(&Incoming) -> (u16, String) + Send + Sync>;

/// A small threaded HTTP server, stopped when dropped.
pub struct Server {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Server {
    /// Serves `handler` on `bind` (port 0: any free port).
    pub fn start(bind: &str, handler: Handler) -> std::io::Result<Server> {
        let listener = TcpListener::bind(bind)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name(format!("http-{addr}"))
            .spawn(move || {
                while !flag.load(Ordering::Relaxed) {
                    match listener.accept() {
                        Ok((s, _)) => {
                            let h = handler.clone();
                            std::thread::spawn(move || serve_one(s, &h));
                        }
                        Err(_) => std::thread::sleep(Duration::from_millis(2)),
                    }
                }
            })?;
        Ok(Server {
            addr,
            stop,
            thread: Some(thread),
        })
    }

    /// Where it listens.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn serve_one(mut s: TcpStream, handler: &Handler) {
    let _ = s.set_nonblocking(false);
    let _ = s.set_read_timeout(Some(Duration::from_secs(2)));
    let _ = s.set_nodelay(true);
    let mut raw = Vec::new();
    let mut buf = [0u8; 4096];
    // Read until the headers and the announced body are in.
    let parsed = loop {
        match s.read(&mut buf) {
            Ok(0) | Err(_) => break parse(&raw, false),
            Ok(n) => raw.extend_from_slice(&buf[..n]),
        }
        if let Ok(p) = parse(&raw, false) {
            break Ok(p);
        }
    };
    let (status, body) = match parsed {
        Ok((_, first, body)) => {
            let mut parts = first.split_whitespace();
            let inc = Incoming {
                method: parts.next().unwrap_or_default().to_string(),
                path: parts.next().unwrap_or_default().to_string(),
                body,
            };
            handler(&inc)
        }
        Err(why) => (
            400,
            serde_json::json!({ "error": why.detail() }).to_string(),
        ),
    };
    let reason = match status {
        200 => "OK",
        400 => "Bad Request",
        404 => "Not Found",
        500 => "Internal Server Error",
        _ => "Status",
    };
    let msg = format!("HTTP/1.1 {status} {reason}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}", body.len());
    let _ = s.write_all(msg.as_bytes());
}

#[cfg(test)]
mod tests {
    use std::io::Write as _;

    /// A peer that answers `chunks` one by one, `pause` apart, on its first connection.
    fn peer(chunks: Vec<Vec<u8>>, pause: Duration) -> String {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap().to_string();
        std::thread::spawn(move || {
            let (mut c, _) = l.accept().unwrap();
            let mut req = [0u8; 1024];
            let _ = c.read(&mut req);
            for ch in chunks {
                if c.write_all(&ch).is_err() {
                    return;
                }
                std::thread::sleep(pause);
            }
        });
        addr
    }

    #[test]
    fn an_answer_trickled_byte_by_byte_runs_out_of_time() {
        let answer = b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\n{}".to_vec();
        let addr = peer(
            answer.iter().map(|b| vec![*b]).collect(),
            Duration::from_millis(100),
        );
        let t = std::time::Instant::now();
        let e = request(&addr, "GET", "/x", None, Duration::from_millis(300)).unwrap_err();
        // (The peer takes 4 s to finish; one deadline for the request ends it at 0.3 s.)
        assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
        assert!(e.to_string().contains("within the timeout"), "{e}");
    }

    #[test]
    fn a_huge_answer_is_refused_not_read_whole() {
        let mut chunks = vec![b"HTTP/1.1 200 OK\r\nContent-Length: 3000000000\r\n\r\n".to_vec()];
        chunks.extend(std::iter::repeat_n(vec![b'0'; 64 * 1024], 64));
        let addr = peer(chunks, Duration::ZERO);
        let e = request(&addr, "GET", "/x", None, Duration::from_secs(5)).unwrap_err();
        assert!(e.to_string().contains("longer than"), "{e}");
    }

    use super::*;

    #[test]
    fn round_trip_and_status() {
        let h: Handler = Arc::new(|r: &Incoming| match (r.method.as_str(), r.path.as_str()) {
            ("POST", "/echo") => (200, String::from_utf8_lossy(&r.body).into_owned()),
            _ => (404, "{}".into()),
        });
        let s = Server::start("127.0.0.1:0", h).unwrap();
        let a = s.addr().to_string();
        let r = request(
            &a,
            "POST",
            "/echo",
            Some(br#"{"speed":0.3}"#),
            Duration::from_secs(1),
        )
        .unwrap();
        assert_eq!(
            (r.status, r.body.as_slice()),
            (200, br#"{"speed":0.3}"#.as_slice())
        );
        assert!(r.wire.0 > 13 && r.wire.1 > 13);
        assert_eq!(
            request(&a, "GET", "/nope", None, Duration::from_secs(1))
                .unwrap()
                .status,
            404
        );
    }

    #[test]
    fn a_closed_port_is_an_io_error() {
        let port = TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let e = request(
            &format!("127.0.0.1:{port}"),
            "GET",
            "/x",
            None,
            Duration::from_millis(200),
        )
        .unwrap_err();
        assert!(matches!(e, HttpError::Io(_)), "{e}");
    }

    #[test]
    fn garbage_is_malformed() {
        assert!(parse(b"hello", true).is_err());
        assert!(
            parse(b"HTTP/1.1 200 OK\r\nContent-Length: 10\r\n\r\nabc", true)
                .unwrap_err()
                .to_string()
                .contains("cut short")
        );
        assert!(parse(b"SMTP 200\r\n\r\n", true).is_err());
    }
}
