//! What a run will cost, estimated before it starts: memory (refused beyond what the machine
//! can hold, unless `--allow-large`) and work (variant-steps, with a rough time on the CPU
//! backend). Every command that can be asked for more than a machine holds checks here first:
//! a 1000 x 1000 x 50 grid, `frf --points 1e8`, `bench --variants 1e8`, a rail run of hours.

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

/// Variant-steps per second per core of the CPU backend on the 7-DOF reference model in f32
/// (measured: an atlas of 2037 cells x 30,000 steps in 2.2 s on 2 cores). Rough: a time
/// estimate, never a limit.
pub const CPU_VARIANT_STEPS_PER_CORE_S: f64 = 1.4e7;

/// What a run will take.
#[derive(Debug, Clone)]
pub struct Estimate {
    /// What is estimated, for the message (`atlas mu-a, 65536 cells`).
    pub what: String,
    pub bytes: f64,
    /// Integration work, 0 for none.
    pub variant_steps: f64,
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

fn gib(b: f64) -> String {
    format!("{:.2} GiB", b / (1u64 << 30) as f64)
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
                gib(self.bytes),
                gib(budget)
            )));
        }
        Ok(())
    }

    /// One line for stderr: memory and work, with a time on `cores` CPU cores.
    pub fn describe(&self, cores: usize) -> String {
        let mut s = format!("{}: about {}", self.what, gib(self.bytes));
        if self.variant_steps > 0.0 {
            let t = self.variant_steps / (CPU_VARIANT_STEPS_PER_CORE_S * cores.max(1) as f64);
            s += &format!(
                ", {} variant-steps (on the CPU about {})",
                crate::io::sig4(self.variant_steps),
                if t < 120.0 { format!("{t:.0} s") } else { format!("{:.0} min", t / 60.0) }
            );
        }
        s
    }
}
