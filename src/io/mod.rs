//! Files in and out. Outputs are written whole or not at all: every file goes to a temporary
//! sibling first and is renamed into place, so a run that fails (or is killed) midway never
//! leaves a half-written CSV or PNG that looks complete. Inputs are read by [`read_input`]:
//! only regular files, and none beyond a stated size, so a pipe cannot hang a command and a
//! huge file is refused before it fills memory.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

mod output_set;
pub use output_set::{manifest_files, manifest_sha256, sha256_hex, OutputSet, MANIFEST};

/// Largest TOML input (preset, sweep, tolerance or dataset spec) read, bytes: the bundled ones
/// are a few kilobytes; a spec a thousand times larger is not a spec.
pub const TOML_INPUT_LIMIT: u64 = 4 << 20;
/// Largest measured-data file (FRF, campaign, history CSV) read, bytes: a 30-column history
/// sampled at 10 kHz for 60 s is about 200 MB.
pub const DATA_INPUT_LIMIT: u64 = 512 << 20;

/// Read a user's input file as text: refused (an `InvalidInput` error saying why) when it is not
/// a regular file (a pipe would block the read forever, a device never end) or is larger than
/// `limit` bytes, before a byte of it is read; a file that grows while it is read stops at the
/// limit and is refused too.
pub fn read_input(path: &Path, limit: u64) -> std::io::Result<String> {
    use std::io::Read as _;
    let invalid = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        let what = if meta.is_dir() { "a folder" } else { "not a regular file (a pipe, socket or device)" };
        return Err(invalid(format!("it is {what}: expected a regular file")));
    }
    let too_large = |n: u64| invalid(format!("it is {n} bytes, larger than the {limit}-byte limit for this input"));
    if meta.len() > limit {
        return Err(too_large(meta.len()));
    }
    let mut text = String::new();
    std::fs::File::open(path)?.take(limit + 1).read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(too_large(text.len() as u64));
    }
    Ok(text)
}

/// A TOML parse error as a message: `line L, column C: what`, never the offending line's text
/// (the toml crate quotes it, and a foreign file named as a spec must not be shown).
pub fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let Some(span) = e.span() else { return e.message().trim().to_string() };
    let before = text.get(..span.start).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("line {line}, column {column}: {}", e.message().trim())
}

/// A number as messages print it: plain where that reads well (1e-4 <= |v| < 1e6, and 0),
/// else scientific, both in the shortest form that reads back to the same value.
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A computed number to 3 significant digits, for sentences: plain for 1e-3 <= |v| < 1e4,
/// else scientific (`2.79e-8`).
pub fn num_short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        format!("{v}")
    } else if (1e-3..1e4).contains(&v.abs()) {
        let decimals = (2 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.2e}")
    }
}

/// `msg` with every over-long decimal literal (over [`LONGEST_LITERAL`] characters, as `{}`
/// prints 1e300 or 1e-300) in [`num`]'s form. A message built with `{}` of a user's number
/// somewhere no one has routed through [`num`] still reads "1e300", not 301 digits; digits
/// inside words (hashes, names) are left alone.
pub fn tame_numbers(msg: &str) -> String {
    let b = msg.as_bytes();
    let mut out = String::with_capacity(msg.len());
    let (mut i, mut kept) = (0, 0);
    let word = |c: u8| c.is_ascii_alphanumeric() || c == b'_' || c == b'.';
    while i < b.len() {
        if !b[i].is_ascii_digit() || (i > 0 && word(b[i - 1])) {
            i += 1;
            continue;
        }
        let start = i;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        if i + 1 < b.len() && b[i] == b'.' && b[i + 1].is_ascii_digit() {
            i += 1;
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
        }
        // A point after the literal ends a sentence; a letter after it makes it part of a word.
        if i - start <= LONGEST_LITERAL || (i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_')) {
            continue;
        }
        if let Ok(v) = msg[start..i].parse::<f64>() {
            out.push_str(&msg[kept..start]);
            out.push_str(&num(v));
            kept = i;
        }
    }
    out.push_str(&msg[kept..]);
    out
}

/// Longest decimal literal [`tame_numbers`] leaves as it is: 17 significant digits, a point
/// and a few zeros.
pub const LONGEST_LITERAL: usize = 24;

/// A computed number to 4 significant digits, plain or scientific as [`num`].
pub fn sig4(v: f64) -> String {
    if !v.is_finite() || v == 0.0 {
        return format!("{v}");
    }
    let e = v.abs().log10().floor() as i32;
    if (-4..6).contains(&e) {
        let decimals = (3 - e).max(0) as usize;
        let t = format!("{v:.decimals$}");
        if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        }
    } else {
        format!("{v:.3e}")
    }
}

/// Write `bytes` to `path` atomically (temp file in the same directory, fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create directory {}", dir.display()))?;
    let name = path.file_name().with_context(|| format!("{} is not a file path", path.display()))?;
    let tmp: PathBuf = dir.join(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("cannot write {}", path.display()))
}

/// Write a JSON value atomically, pretty-printed.
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    write_atomic(path, serde_json::to_string_pretty(value)?.as_bytes())
}

/// A CSV table built in memory, then written atomically. Floats use Rust's shortest
/// round-trip formatting, so the same numbers always give the same bytes.
#[derive(Debug, Clone, Default)]
pub struct Csv {
    text: String,
    columns: usize,
}

impl Csv {
    pub fn new(header: &[&str]) -> Self {
        Csv { text: header.join(",") + "\n", columns: header.len() }
    }

    pub fn row(&mut self, cells: &[Cell]) {
        assert_eq!(cells.len(), self.columns, "CSV row width must match the header");
        format_row(cells, &mut self.text);
    }

    pub fn as_str(&self) -> &str {
        &self.text
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.text.as_bytes())
    }
}

/// Append one CSV row (with its newline): floats in shortest round-trip form, strings
/// quoted where they hold a comma, quote or newline.
fn format_row(cells: &[Cell], out: &mut String) {
    for (i, c) in cells.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        match c {
            Cell::F(v) => write!(out, "{v:?}").expect("write to String"),
            Cell::I(v) => write!(out, "{v}").expect("write to String"),
            Cell::S(s) => {
                if s.contains([',', '"', '\n']) {
                    write!(out, "\"{}\"", s.replace('"', "\"\"")).expect("write to String")
                } else {
                    out.push_str(s)
                }
            }
        }
    }
    out.push('\n');
}

/// A CSV written row by row to disk (temporary sibling, renamed by [`CsvFile::finish`]), for
/// tables too long to hold as text: long histories. The same bytes as [`Csv`].
pub struct CsvFile {
    path: PathBuf,
    tmp: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    columns: usize,
    line: String,
}

impl CsvFile {
    pub fn create(path: &Path, header: &[&str]) -> Result<CsvFile> {
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let name = path.file_name().with_context(|| format!("{} is not a file path", path.display()))?;
        let tmp = dir.join(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id()));
        let f = std::fs::File::create(&tmp).with_context(|| format!("cannot write {}", path.display()))?;
        let mut w = CsvFile {
            path: path.to_path_buf(),
            tmp,
            out: std::io::BufWriter::new(f),
            columns: header.len(),
            line: String::new(),
        };
        w.out
            .write_all((header.join(",") + "\n").as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(w)
    }

    pub fn row(&mut self, cells: &[Cell]) -> Result<()> {
        assert_eq!(cells.len(), self.columns, "CSV row width must match the header");
        self.line.clear();
        format_row(cells, &mut self.line);
        self.out.write_all(self.line.as_bytes()).with_context(|| format!("cannot write {}", self.path.display()))
    }

    pub fn finish(self) -> Result<()> {
        let CsvFile { path, tmp, out, .. } = self;
        let f = out.into_inner().map_err(|e| anyhow::anyhow!("cannot write {}: {}", path.display(), e.error()))?;
        f.sync_all().with_context(|| format!("cannot write {}", path.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))
    }
}

/// One CSV cell.
#[derive(Debug, Clone)]
pub enum Cell {
    F(f64),
    I(i64),
    S(String),
}

/// Provenance recorded beside every output: what produced it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Provenance {
    pub pantoscope_version: &'static str,
    pub command: String,
    pub preset: String,
    pub model: String,
    pub kind: &'static str,
    pub parameters: Vec<(&'static str, f64)>,
    pub effects: Vec<(&'static str, bool)>,
    pub precision: &'static str,
}

impl Provenance {
    pub fn new(command: &str, model: &crate::model::Model) -> Self {
        Provenance {
            pantoscope_version: crate::VERSION,
            command: command.to_string(),
            preset: model.origin.clone(),
            model: model.name.clone(),
            kind: model.kind.key(),
            parameters: model.params.iter().collect(),
            effects: model.params.effects_iter().collect(),
            precision: "f64",
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn over_long_literals_are_tamed_and_the_rest_kept() {
        use super::tame_numbers;
        let big = format!("{}", 1e300);
        let tiny = format!("{}", -1e-300);
        assert_eq!(tame_numbers(&format!("--mu-max {big}: expected (0, 5]")), "--mu-max 1e300: expected (0, 5]");
        assert_eq!(tame_numbers(&format!("dt = {tiny} s.")), "dt = -1e-300 s.");
        assert_eq!(tame_numbers(&format!("x -{big}.")), "x -1e300.");
        // 17-digit values, hashes, names and version numbers stay.
        for keep in [
            "0.30000000000000004 and 123456789012345678",
            "sha256 a3f0000000000000000000000000000000000000000000001b",
            "file run_000000000000000000000000000001.csv",
            "pantoscope 0.1.0, line 12, column 3",
        ] {
            assert_eq!(tame_numbers(keep), keep);
        }
    }

    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "temp files left: {names:?}");
    }

    #[test]
    fn csv_quotes_and_round_trips_floats() {
        let mut c = Csv::new(&["x", "name"]);
        c.row(&[Cell::F(0.1), Cell::S("a,b".into())]);
        assert_eq!(c.as_str(), "x,name\n0.1,\"a,b\"\n");
    }
}
