//! `pantoscope serve DIR`: a small HTTP server on 127.0.0.1 that serves an output folder (its
//! `index.html`, figures and tables) and answers the viewer's requests for one cell of an atlas
//! or comparison ([`cell`]): `GET /api/cell?panel=P&cell=N` gives the cell's modes and a time
//! history run on the CPU with the atlas' own settings, as JSON.
//!
//! Bounds, so a page or a stray client cannot hurt the machine: loopback only; GET and HEAD
//! only; no request body; the URL at most [`MAX_URL_BYTES`]; paths resolved inside DIR (a `..`
//! segment, a backslash or a link leading out is refused); at most [`MAX_CONCURRENT_CELLS`]
//! cells computed at once (more are answered 503, try again); a fixed pool of worker threads.
//! [`Server::run`] returns when its stop flag is set (the CLI sets it on Ctrl-C / SIGTERM).

pub mod cell;

use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use tiny_http::{Header, Method, Request, Response};

pub use cell::{CellError, CellReport, PanelRecord};

/// Longest request URL (bytes): a cell request is a few dozen.
pub const MAX_URL_BYTES: usize = 2048;
/// Cells computed at the same time; a request beyond is answered 503.
pub const MAX_CONCURRENT_CELLS: usize = 2;
/// Worker threads answering requests (files keep flowing while cells compute).
pub const WORKERS: usize = 4;

/// A bound server over one folder.
pub struct Server {
    http: tiny_http::Server,
    root: PathBuf,
    busy: AtomicUsize,
    answered: AtomicUsize,
    log: bool,
}

/// An answer: status, content type, body.
#[derive(Debug)]
struct Answer {
    status: u16,
    content_type: &'static str,
    body: Body,
}

#[derive(Debug)]
enum Body {
    Bytes(Vec<u8>),
    File(std::fs::File),
}

impl Answer {
    fn text(status: u16, message: impl Into<String>) -> Answer {
        let mut m = message.into();
        m.push('\n');
        Answer { status, content_type: "text/plain; charset=utf-8", body: Body::Bytes(m.into_bytes()) }
    }

    fn json(status: u16, value: &impl serde::Serialize) -> Answer {
        let body = serde_json::to_vec(value).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}").into_bytes());
        Answer { status, content_type: "application/json", body: Body::Bytes(body) }
    }

    fn error(status: u16, message: impl Into<String>) -> Answer {
        Answer::json(status, &serde_json::json!({ "error": message.into() }))
    }
}

fn content_type(path: &Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "html" => "text/html; charset=utf-8",
        "png" => "image/png",
        "csv" => "text/csv; charset=utf-8",
        "json" => "application/json",
        "md" => "text/markdown; charset=utf-8",
        "toml" | "txt" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// Percent-decoding of a URL path; `None` for a malformed escape or text that is not UTF-8.
fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = s.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// The file of `root` a URL path names, or why not: 403 outside the folder, 404 absent.
fn resolve(root: &Path, url_path: &str) -> Result<PathBuf, Answer> {
    let decoded = percent_decode(url_path).ok_or_else(|| Answer::text(400, "malformed percent-escape in the path"))?;
    let rel = decoded.trim_start_matches('/');
    let rel = if rel.is_empty() || rel.ends_with('/') { format!("{rel}index.html") } else { rel.to_string() };
    if rel.contains('\\') || rel.contains('\0') {
        return Err(Answer::text(403, format!("{url_path}: refused: not a path inside the served folder")));
    }
    let p = Path::new(&rel);
    if !p.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err(Answer::text(
            403,
            format!("{url_path}: refused: `..` or an absolute path leads outside the served folder"),
        ));
    }
    // Hidden files (the set's manifest, partial folders) are not part of the output.
    if p.components().any(|c| c.as_os_str().to_string_lossy().starts_with('.')) {
        return Err(Answer::text(404, format!("{url_path}: not found")));
    }
    let full = root.join(p);
    let real = std::fs::canonicalize(&full).map_err(|_| Answer::text(404, format!("{url_path}: not found")))?;
    if !real.starts_with(root) {
        return Err(Answer::text(403, format!("{url_path}: refused: a link leading outside the served folder")));
    }
    if !real.is_file() {
        return Err(Answer::text(404, format!("{url_path}: not a file")));
    }
    Ok(real)
}

/// `panel=P&cell=N` of a cell request; unknown keys and non-numbers refused.
fn cell_query(query: &str) -> Result<(usize, usize), String> {
    let (mut panel, mut cell) = (0usize, None);
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair.split_once('=').ok_or_else(|| format!("`{pair}`: expected key=value"))?;
        let n = || v.parse::<usize>().map_err(|_| format!("{k}={v}: expected a cell or panel number (0, 1, 2, ...)"));
        match k {
            "panel" => panel = n()?,
            "cell" => cell = Some(n()?),
            "map" if v == "0" => {}
            "map" => return Err(format!("map={v}: this page has one map set (0)")),
            _ => return Err(format!("`{k}`: unknown; a cell request is /api/cell?panel=P&cell=N")),
        }
    }
    Ok((panel, cell.ok_or("no `cell=N`: a cell request is /api/cell?panel=P&cell=N")?))
}

impl Server {
    /// Bind to `127.0.0.1:port` (0: a free port) over the folder `dir`.
    pub fn bind(dir: &Path, port: u16, log: bool) -> Result<Server> {
        let root = std::fs::canonicalize(dir)
            .with_context(|| format!("{}: cannot serve it (expected an output folder)", dir.display()))?;
        if !root.is_dir() {
            return Err(
                crate::InputError(format!("{}: not a folder (expected an output folder)", dir.display())).into()
            );
        }
        if !root.join("index.html").is_file() {
            return Err(crate::InputError(format!(
                "{}: has no index.html (expected a folder written by pantoscope)",
                dir.display()
            ))
            .into());
        }
        let http = tiny_http::Server::http(("127.0.0.1", port))
            .map_err(|e| anyhow::anyhow!("cannot listen on 127.0.0.1:{port}: {e}"))?;
        Ok(Server { http, root, busy: AtomicUsize::new(0), answered: AtomicUsize::new(0), log })
    }

    /// The address the page opens.
    pub fn url(&self) -> String {
        match self.http.server_addr().to_ip() {
            Some(a) => format!("http://{a}/"),
            None => "http://127.0.0.1/".into(),
        }
    }

    pub fn port(&self) -> u16 {
        self.http.server_addr().to_ip().map_or(0, |a| a.port())
    }

    /// Requests answered so far.
    pub fn answered(&self) -> usize {
        self.answered.load(Ordering::Relaxed)
    }

    /// Answer requests on [`WORKERS`] threads until `stop` is set; requests in flight finish.
    pub fn run(&self, stop: &AtomicBool) {
        std::thread::scope(|s| {
            for _ in 0..WORKERS {
                s.spawn(|| {
                    while !stop.load(Ordering::Relaxed) {
                        match self.http.recv_timeout(Duration::from_millis(100)) {
                            Ok(Some(rq)) => self.answer(rq),
                            Ok(None) => {}
                            Err(_) => std::thread::sleep(Duration::from_millis(50)),
                        }
                    }
                });
            }
        });
    }

    fn answer(&self, rq: Request) {
        let t0 = Instant::now();
        let (method, url) = (rq.method().clone(), rq.url().to_string());
        let a = self.route(&rq);
        let status = a.status;
        let headers = [
            Header::from_bytes(&b"Content-Type"[..], a.content_type.as_bytes()).expect("static header"),
            Header::from_bytes(&b"Cache-Control"[..], &b"no-store"[..]).expect("static header"),
            Header::from_bytes(&b"X-Content-Type-Options"[..], &b"nosniff"[..]).expect("static header"),
        ];
        fn with<R: std::io::Read>(mut r: Response<R>, headers: [Header; 3]) -> Response<R> {
            for h in headers {
                r.add_header(h);
            }
            r
        }
        // A client that went away is no error of the server's.
        let _ = match a.body {
            Body::Bytes(b) => rq.respond(with(Response::from_data(b).with_status_code(status), headers)),
            Body::File(f) => rq.respond(with(Response::from_file(f).with_status_code(status), headers)),
        };
        self.answered.fetch_add(1, Ordering::Relaxed);
        if self.log && (url.starts_with("/api/") || status >= 400) {
            let shown: String = url.chars().take(120).collect();
            eprintln!("serve: {method} {shown} -> {status} in {:.0} ms", t0.elapsed().as_secs_f64() * 1e3);
        }
    }

    fn route(&self, rq: &Request) -> Answer {
        // The page's own address only: a foreign site rebinding its name to 127.0.0.1 (DNS
        // rebinding) sends its own name as Host and is refused.
        let port = self.port();
        let host = rq.headers().iter().find(|h| h.field.equiv("Host")).map(|h| h.value.as_str().to_string());
        if !host.as_deref().is_some_and(|h| h == format!("127.0.0.1:{port}") || h == format!("localhost:{port}")) {
            return Answer::text(
                421,
                format!(
                    "Host {:?}: this server answers only 127.0.0.1:{port} or localhost:{port}",
                    host.unwrap_or_default()
                ),
            );
        }
        if !matches!(rq.method(), Method::Get | Method::Head) {
            return Answer::text(405, format!("{}: only GET and HEAD are served", rq.method()));
        }
        if rq.url().len() > MAX_URL_BYTES {
            return Answer::text(414, format!("the URL is {} bytes, more than {MAX_URL_BYTES}", rq.url().len()));
        }
        if rq.body_length().is_some_and(|n| n > 0) {
            return Answer::text(413, "a request to this server carries no body");
        }
        let (path, query) = rq.url().split_once('?').unwrap_or((rq.url(), ""));
        if path == "/api/cell" {
            return self.cell(query);
        }
        if path.starts_with("/api/") {
            return Answer::error(404, format!("{path}: unknown; the server answers /api/cell?panel=P&cell=N"));
        }
        match resolve(&self.root, path) {
            Ok(file) => match std::fs::File::open(&file) {
                Ok(f) => Answer { status: 200, content_type: content_type(&file), body: Body::File(f) },
                Err(e) => Answer::text(500, format!("{path}: cannot read: {e}")),
            },
            Err(a) => a,
        }
    }

    fn cell(&self, query: &str) -> Answer {
        let (panel, cell) = match cell_query(query) {
            Ok(x) => x,
            Err(e) => return Answer::error(400, e),
        };
        // A permit or a refusal: the machine computes at most MAX_CONCURRENT_CELLS at once. The
        // permit is returned however the computation ends (a panic included).
        struct Permit<'a>(&'a AtomicUsize);
        impl Drop for Permit<'_> {
            fn drop(&mut self) {
                self.0.fetch_sub(1, Ordering::AcqRel);
            }
        }
        let _permit = Permit(&self.busy);
        if self.busy.fetch_add(1, Ordering::AcqRel) >= MAX_CONCURRENT_CELLS {
            return Answer::error(503, format!("busy: {MAX_CONCURRENT_CELLS} cells are being computed; try again"));
        }
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let panels = cell::panels(&self.root)?;
            let p = panels.get(panel).ok_or_else(|| {
                CellError::BadRequest(format!(
                    "panel {panel} is not a panel of this page: expected 0..={}",
                    panels.len().saturating_sub(1)
                ))
            })?;
            p.run(cell)
        }))
        .unwrap_or_else(|_| Err(CellError::Failed(format!("cell {cell}: the computation failed unexpectedly"))));
        match r {
            Ok(report) => Answer::json(200, &report),
            Err(e @ CellError::BadRequest(_)) => Answer::error(400, e.to_string()),
            Err(e @ CellError::NoCells(_)) => Answer::error(404, e.to_string()),
            Err(e @ CellError::Failed(_)) => Answer::error(500, e.to_string()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_stay_inside_the_folder() {
        let dir = tempfile::tempdir().unwrap();
        let root = std::fs::canonicalize(dir.path()).unwrap();
        std::fs::create_dir(root.join("sub")).unwrap();
        std::fs::write(root.join("index.html"), "x").unwrap();
        std::fs::write(root.join("sub/a.png"), "x").unwrap();
        std::fs::write(root.join(".pantoscope-manifest.json"), "x").unwrap();
        std::os::unix::fs::symlink("/etc", root.join("out")).unwrap();
        assert_eq!(resolve(&root, "/").unwrap(), root.join("index.html"));
        assert_eq!(resolve(&root, "/sub/a.png").unwrap(), root.join("sub/a.png"));
        assert_eq!(resolve(&root, "/sub%2Fa.png").unwrap(), root.join("sub/a.png"));
        for (p, status) in [
            ("/../etc/passwd", 403),
            ("/%2e%2e/etc/passwd", 403),
            ("/sub/../../x", 403),
            ("/..%5cx", 403),
            ("/out/passwd", 403),
            ("/.pantoscope-manifest.json", 404),
            ("/nothing.png", 404),
            ("/sub", 404),
            ("/%zz", 400),
        ] {
            let a = resolve(&root, p).unwrap_err();
            assert_eq!(a.status, status, "{p}");
        }
    }

    #[test]
    fn cell_queries_are_strict() {
        assert_eq!(cell_query("panel=1&cell=7"), Ok((1, 7)));
        assert_eq!(cell_query("cell=0"), Ok((0, 0)));
        for q in ["", "cell=-1", "cell=x", "cell=1&evil=2", "panel=1", "cell", "map=1&cell=0"] {
            assert!(cell_query(q).is_err(), "{q}");
        }
    }
}
