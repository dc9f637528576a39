//! Contact-force statistics as the field reports them (EN 50317/50318 practice): mean,
//! standard deviation, statistical max/min (mean +/- 3 sigma), actual max/min, contact-loss
//! percentage and uplift at the supports, over a window that leaves out the run-in; on the
//! force low-pass filtered at 20 Hz and unfiltered.
//!
//! The filter is a 4th-order Butterworth low-pass (two biquads, bilinear transform with
//! pre-warping) run causally alongside the integration, as a measuring chain's filter runs:
//! the statistics are accumulated on the fly in both backends, so an ensemble never has to
//! keep its histories.

use serde::Serialize;

/// Cut-off of the filtered statistics, Hz.
pub const FILTER_HZ: f64 = 20.0;

pub use crate::signal::{butterworth4, gain, Biquad};

/// Statistics of one signal over the window.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct SignalStats {
    pub mean_n: f64,
    pub std_n: f64,
    pub stat_max_n: f64,
    pub stat_min_n: f64,
    pub max_n: f64,
    pub min_n: f64,
}

impl SignalStats {
    /// From shifted sums (`sum (f - shift)`, `sum (f - shift)^2`) over `n` samples.
    pub fn from_sums(n: f64, shift: f64, sum: f64, sum2: f64, min: f64, max: f64) -> SignalStats {
        let mean_d = sum / n;
        let var = (sum2 / n - mean_d * mean_d).max(0.0);
        let (mean, std) = (shift + mean_d, var.sqrt());
        SignalStats {
            mean_n: mean,
            std_n: std,
            stat_max_n: mean + 3.0 * std,
            stat_min_n: mean - 3.0 * std,
            max_n: max,
            min_n: min,
        }
    }
}

/// The contact quality of one run.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct ContactStats {
    pub raw: SignalStats,
    /// Low-pass filtered at [`FILTER_HZ`].
    pub filtered: SignalStats,
    /// Share of the window's samples with no contact (f_c = 0), percent.
    pub contact_loss_pct: f64,
    /// Largest upward displacement of a support (span mark for Winkler rails) while the
    /// pantograph was within half a span of it, m.
    pub uplift_at_support_m: f64,
    /// Largest upward rail displacement at the contact point, m.
    pub uplift_at_contact_m: f64,
    /// Samples in the window.
    pub samples: u64,
    /// The run produced NaN/inf (or blew up): no statistic is valid.
    pub non_finite: bool,
}

impl ContactStats {
    pub const COLUMNS: [&'static str; 15] = [
        "mean_n",
        "std_n",
        "stat_max_n",
        "stat_min_n",
        "max_n",
        "min_n",
        "filt_mean_n",
        "filt_std_n",
        "filt_stat_max_n",
        "filt_stat_min_n",
        "filt_max_n",
        "filt_min_n",
        "contact_loss_pct",
        "uplift_at_support_mm",
        "uplift_at_contact_mm",
    ];

    /// The inverse of [`Self::values`] (uplifts in mm there), for CSVs read back.
    pub fn from_values(v: &[f64], non_finite: bool) -> ContactStats {
        let sig = |o: usize| SignalStats {
            mean_n: v[o],
            std_n: v[o + 1],
            stat_max_n: v[o + 2],
            stat_min_n: v[o + 3],
            max_n: v[o + 4],
            min_n: v[o + 5],
        };
        ContactStats {
            raw: sig(0),
            filtered: sig(6),
            contact_loss_pct: v[12],
            uplift_at_support_m: v[13] * 1e-3,
            uplift_at_contact_m: v[14] * 1e-3,
            samples: 0,
            non_finite,
        }
    }

    pub fn values(&self) -> [f64; 15] {
        let (r, f) = (&self.raw, &self.filtered);
        let v = [
            r.mean_n,
            r.std_n,
            r.stat_max_n,
            r.stat_min_n,
            r.max_n,
            r.min_n,
            f.mean_n,
            f.std_n,
            f.stat_max_n,
            f.stat_min_n,
            f.max_n,
            f.min_n,
            self.contact_loss_pct,
            self.uplift_at_support_m * 1e3,
            self.uplift_at_contact_m * 1e3,
        ];
        if self.non_finite {
            [f64::NAN; 15]
        } else {
            v
        }
    }
}
