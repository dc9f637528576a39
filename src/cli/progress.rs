//! What a running command tells on stderr: on a terminal an indicatif bar per stage (done/total,
//! rate, ETA); otherwise (a log, a pipe, CI) one line as each stage begins and one as it ends,
//! with its time; nothing with `--quiet`. Results go to stdout and are never mixed in.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

static QUIET: AtomicBool = AtomicBool::new(false);

/// `--quiet`: no progress and no notes (errors and warnings still print).
pub fn set_quiet(q: bool) {
    QUIET.store(q, Ordering::Relaxed);
}

pub fn quiet() -> bool {
    QUIET.load(Ordering::Relaxed)
}

/// An informational line on stderr (estimates, what runs where), unless quiet.
pub fn note(msg: impl std::fmt::Display) {
    if !quiet() {
        eprintln!("pantoscope: {msg}");
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Quiet,
    Lines,
    Bar,
}

struct Current {
    name: String,
    units: u64,
    started: Instant,
    bar: Option<ProgressBar>,
}

/// One command's progress: stages in sequence, each with its units.
pub struct Reporter {
    command: String,
    mode: Mode,
    current: Mutex<Option<Current>>,
    /// The stage [`Reporter::set`] last saw finish: a repeated final `done == total` call (a
    /// refined atlas reports its last level twice) does not open it again.
    finished: Mutex<Option<String>>,
}

impl Reporter {
    pub fn new(command: impl Into<String>) -> Reporter {
        let mode = if quiet() {
            Mode::Quiet
        } else if std::io::stderr().is_terminal() {
            Mode::Bar
        } else {
            Mode::Lines
        };
        Reporter { command: command.into(), mode, current: Mutex::new(None), finished: Mutex::new(None) }
    }

    /// Set the current stage's done count (for callers that report `done of total`); a stage
    /// of that total begins on the first call.
    pub fn set(&self, stage: &str, done: usize, total: usize) {
        let again = self.finished.lock().map(|f| f.as_deref() == Some(stage)).unwrap_or(false);
        if again && done >= total {
            return;
        }
        let starts = self.current.lock().map(|c| c.as_ref().is_none_or(|c| c.name != stage)).unwrap_or(false);
        if starts {
            pantoscope::progress::Progress::begin(self, stage, total as u64);
        }
        if let Ok(c) = self.current.lock() {
            if let Some(bar) = c.as_ref().and_then(|c| c.bar.as_ref()) {
                bar.set_position(done as u64);
            }
        }
        if done >= total {
            pantoscope::progress::Progress::end(self);
            if let Ok(mut f) = self.finished.lock() {
                *f = Some(stage.to_string());
            }
        }
    }

    /// A done-of-total callback for the library's `FnMut(usize, usize)` progress arguments.
    pub fn counter<'a>(&'a self, stage: &'a str) -> impl FnMut(usize, usize) + 'a {
        move |done, total| self.set(stage, done, total)
    }
}

fn seconds(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.1} s")
    } else {
        format!("{:.1} min", s / 60.0)
    }
}

impl pantoscope::progress::Progress for Reporter {
    fn begin(&self, stage: &str, units: u64) {
        let Ok(mut c) = self.current.lock() else { return };
        if let Some(prev) = c.take() {
            finish(&self.command, self.mode, prev);
        }
        let bar = match self.mode {
            Mode::Quiet => None,
            Mode::Lines => {
                let of = if units > 1 { format!(" ({units})") } else { String::new() };
                eprintln!("{}: {stage}{of} ...", self.command);
                None
            }
            Mode::Bar => {
                let b = if units > 0 {
                    let b = ProgressBar::with_draw_target(Some(units), ProgressDrawTarget::stderr());
                    b.set_style(
                        ProgressStyle::with_template(
                            "{prefix}: {msg} [{bar:28}] {human_pos}/{human_len} ({elapsed}, ETA {eta})",
                        )
                        .expect("a fixed template")
                        .progress_chars("=> "),
                    );
                    b
                } else {
                    let b = ProgressBar::new_spinner();
                    b.set_style(
                        ProgressStyle::with_template("{prefix}: {msg} {spinner} ({elapsed})")
                            .expect("a fixed template"),
                    );
                    b
                };
                b.set_prefix(self.command.clone());
                b.set_message(stage.to_string());
                if units == 0 {
                    b.enable_steady_tick(std::time::Duration::from_millis(200));
                }
                Some(b)
            }
        };
        *c = Some(Current { name: stage.to_string(), units, started: Instant::now(), bar });
    }

    fn advance(&self, n: u64) {
        if let Ok(c) = self.current.lock() {
            if let Some(bar) = c.as_ref().and_then(|c| c.bar.as_ref()) {
                bar.inc(n);
            }
        }
    }

    fn end(&self) {
        if let Some(prev) = self.current.lock().ok().and_then(|mut c| c.take()) {
            finish(&self.command, self.mode, prev);
        }
    }
}

fn finish(command: &str, mode: Mode, c: Current) {
    let t = seconds(c.started.elapsed().as_secs_f64());
    if let Some(bar) = c.bar {
        bar.finish_and_clear();
    }
    let of = if c.units > 1 { format!(" ({})", c.units) } else { String::new() };
    if mode != Mode::Quiet {
        eprintln!("{command}: {}{of} done in {t}", c.name);
    }
}

impl Drop for Reporter {
    fn drop(&mut self) {
        pantoscope::progress::Progress::end(self);
    }
}
