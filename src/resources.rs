//! What a run will cost, estimated before it starts: memory (refused beyond what the machine
//! can hold, unless `--allow-large`) and work (variant-steps, cells analysed on the host). Every
//! command that can be asked for more than a machine holds checks here first: a 1000 x 1000 x
//! 50 grid, `frf --points 1e8`, `bench --variants 1e8`, a rail run of hours.
//!
//! Times are never guessed from a constant: a [`Rate`] is measured on this run's own backend
//! and cells (a short probe, [`crate::atlas::SweepKind::rate`]) and the estimate scales it.

use crate::error::InputError;

/// Bytes a friction-atlas cell keeps until the run ends (result, CSV row, figure grids).
pub const ATLAS_CELL_BYTES: f64 = 600.0;
/// Bytes a variant takes while integrated (its `VarData`, system share, accumulators).
pub const VARIANT_BYTES: f64 = 1600.0;
/// Bytes a recorded history sample takes (with its share of the figure).
pub const HISTORY_SAMPLE_BYTES: f64 = 120.0;
/// Bytes an FRF point takes (two configurations, CSV row, figure).
pub const FRF_POINT_BYTES: f64 = 400.0;
/// Bytes a rail history sample takes (`rail::kernel::Sample` and its share of the figure).
pub const RAIL_SAMPLE_BYTES: f64 = 100.0;

/// What a run will take.
#[derive(Debug, Clone)]
pub struct Estimate {
    /// What is estimated, for the message (`atlas mu-a, 65536 cells`).
    pub what: String,
    pub bytes: f64,
    /// Integration work, 0 for none.
    pub variant_steps: f64,
}

/// The longest a run may be expected to take (s) before it is refused unless `--allow-large`:
/// a day, beyond which a run belongs on a cluster (shards) or in a smaller spec.
pub const MAX_EXPECTED_S: f64 = 24.0 * 3600.0;

/// An estimate with the run's expected wall time from rates measured on this machine just
/// now, and how that time was reckoned.
#[derive(Debug, Clone)]
pub struct Plan {
    pub estimate: Estimate,
    pub seconds: f64,
    /// The rates and counts the time rests on, for the message.
    pub basis: String,
}

impl Plan {
    /// Refuse a run beyond this machine's memory or [`MAX_EXPECTED_S`], unless `allow_large`.
    pub fn check(&self, allow_large: bool) -> Result<(), InputError> {
        self.estimate.check(allow_large)?;
        if !allow_large && (self.seconds.is_nan() || self.seconds > MAX_EXPECTED_S) {
            return Err(InputError(format!(
                "{}: expected to take about {} ({}), more than the {} a run may take here: make it smaller (maps \
                 can be split with --shard i/n), or pass --allow-large to run it anyway",
                self.estimate.what,
                duration(self.seconds),
                self.basis,
                duration(MAX_EXPECTED_S)
            )));
        }
        Ok(())
    }

    /// One line for stderr: memory, work and the expected time.
    pub fn describe(&self) -> String {
        format!("{}; expected time about {} ({})", self.estimate.describe(), duration(self.seconds), self.basis)
    }
}

/// Rates measured on this machine and backend, for the cells of this run.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Rate {
    /// Wall seconds of host work (model, linear analysis, batch) per cell, all cores busy.
    pub host_s_per_cell: f64,
    /// Integrated variant-steps per wall second (0 where nothing was integrated).
    pub variant_steps_per_s: f64,
}

impl Rate {
    /// Seconds for `cells` cells and `variant_steps` of integration at this rate.
    pub fn seconds(&self, cells: f64, variant_steps: f64) -> f64 {
        let integrate = if variant_steps > 0.0 && self.variant_steps_per_s > 0.0 {
            variant_steps / self.variant_steps_per_s
        } else {
            0.0
        };
        cells * self.host_s_per_cell + integrate
    }
}

/// `0.8 s`, `13 s`, `4.2 min`, `3.1 h`.
pub fn duration(s: f64) -> String {
    match s {
        s if !s.is_finite() => "an unknown time".to_string(),
        s if s < 10.0 => format!("{s:.1} s"),
        s if s < 120.0 => format!("{s:.0} s"),
        s if s < 7200.0 => format!("{:.1} min", s / 60.0),
        s => format!("{:.1} h", s / 3600.0),
    }
}

/// Memory this process may plan to use: half of what the system reports available (Linux
/// `MemAvailable`), or 4 GiB where that cannot be read.
pub fn memory_budget() -> f64 {
    let avail = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("MemAvailable:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map(|kb| kb * 1024.0)
    });
    0.5 * avail.unwrap_or(8.0 * (1u64 << 30) as f64)
}

/// Bytes in the unit that shows them (`740 KiB`, `38 MiB`, `2.41 GiB`), never `0.00 GiB`.
pub fn bytes(b: f64) -> String {
    const K: f64 = 1024.0;
    match b {
        b if !b.is_finite() => format!("{b}"),
        b if b < K => format!("{b:.0} B"),
        b if b < K * K => format!("{:.0} KiB", b / K),
        b if b < K * K * K => format!("{:.0} MiB", b / (K * K)),
        b => format!("{:.2} GiB", b / (K * K * K)),
    }
}

impl Estimate {
    /// Refuse what the machine cannot hold (unless `allow_large`); the message gives the
    /// estimate, the budget and the flag.
    pub fn check(&self, allow_large: bool) -> Result<(), InputError> {
        let budget = memory_budget();
        if !allow_large && (self.bytes.is_nan() || self.bytes > budget) {
            return Err(InputError(format!(
                "{}: needs about {} of memory, more than this machine can give ({} of it available to one run): \
                 make it smaller (an atlas can also be split with --shard i/n), or pass --allow-large to try anyway",
                self.what,
                bytes(self.bytes),
                bytes(budget)
            )));
        }
        Ok(())
    }

    /// One line for stderr: memory and work.
    pub fn describe(&self) -> String {
        let mut s = format!("{}: about {} of memory", self.what, bytes(self.bytes));
        if self.variant_steps > 0.0 {
            s += &format!(", {} variant-steps", crate::io::sig4(self.variant_steps));
        }
        s
    }

    /// The time of `cells` cells and this estimate's integration at a measured `rate` on
    /// `backend`: one line for stderr.
    pub fn describe_time(&self, cells: f64, rate: &Rate, backend: &str) -> String {
        let mut how = format!("{:.2} ms of host work per cell", rate.host_s_per_cell * 1e3);
        if self.variant_steps > 0.0 && rate.variant_steps_per_s > 0.0 {
            how += &format!(", {} variant-steps/s", crate::io::sig4(rate.variant_steps_per_s));
        }
        format!(
            "expected time about {} on {backend} (rates measured on this run's cells just now: {how})",
            duration(rate.seconds(cells, self.variant_steps))
        )
    }
}
