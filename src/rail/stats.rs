//! Contact-force statistics as the field reports them (EN 50317/50318 practice): mean,
//! standard deviation, statistical max/min (mean +/- 3 sigma), actual max/min, contact-loss
//! percentage and uplift at the supports, over a window that leaves out the run-in; on the
//! force low-pass filtered at 20 Hz and unfiltered.
//!
//! The filter is a 4th-order Butterworth low-pass (two biquads, bilinear transform with
//! pre-warping) run causally alongside the integration, as a measuring chain's filter runs:
//! the statistics are accumulated on the fly in both backends, so an ensemble never has to
//! keep its histories.
//!
//! [`SpanTrend`] says whether the window is stationary: a window over which the peaks grow
//! span after span describes its own length, not the run.

use serde::Serialize;

/// Cut-off of the filtered statistics, Hz.
pub const FILTER_HZ: f64 = 20.0;

use crate::io::sig4;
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

/// Relative change between the first and the last third of a window beyond which its per-span
/// peaks are called non-stationary (with [`TREND_SIGMAS`]): 10 % moves a statistical maximum
/// by more than a design margin would cover.
pub const TREND_CHANGE: f64 = 0.10;

/// Standard errors (from the span-to-span scatter within each third) the change must also
/// exceed: a difference that scatter alone would rarely give.
pub const TREND_SIGMAS: f64 = 2.0;

/// Whether a quantity's per-span peaks hold steady over the statistics window: the statistics
/// of a window describe the run only when they do. The test: the mean of the largest value
/// in each whole span of the first third of the window's spans against that of the last
/// third; non-stationary where they differ by more than [`TREND_CHANGE`] of the larger and by
/// more than [`TREND_SIGMAS`] standard errors of the difference.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SpanTrend {
    /// What was compared.
    pub quantity: String,
    pub unit: String,
    /// The largest value in each whole span inside the window, in order of position.
    pub span_peaks: Vec<f64>,
    pub first_third_mean: f64,
    pub last_third_mean: f64,
    /// `(last - first) / max(|first|, |last|)`, percent.
    pub change_pct: f64,
    /// Standard error of `last - first` from the scatter within the two thirds.
    pub standard_error: f64,
    pub stationary: bool,
}

impl SpanTrend {
    /// The trend of `value` over the whole spans (`[k s, (k + 1) s)`) inside `window` (m) of
    /// samples at positions `x` (m); `None` with fewer than three whole spans (nothing to compare).
    pub fn of(
        (quantity, unit): (&str, &str),
        x: &[f64],
        value: &[f64],
        window: (f64, f64),
        span: f64,
    ) -> Option<SpanTrend> {
        if span.is_nan() || span <= 0.0 {
            return None;
        }
        let first = (window.0 / span - 1e-9).ceil() as i64;
        let last = (window.1 / span + 1e-9).floor() as i64;
        let mut peaks = vec![f64::NEG_INFINITY; (last - first).max(0) as usize];
        for (&xi, &v) in x.iter().zip(value) {
            let k = (xi / span).floor() as i64 - first;
            if (0..peaks.len() as i64).contains(&k) && v.is_finite() {
                peaks[k as usize] = peaks[k as usize].max(v);
            }
        }
        if peaks.len() < 3 || peaks.iter().any(|p| !p.is_finite()) {
            return None;
        }
        let n3 = peaks.len() / 3;
        let stats = |p: &[f64]| {
            let m = p.iter().sum::<f64>() / p.len() as f64;
            let var =
                if p.len() > 1 { p.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (p.len() - 1) as f64 } else { 0.0 };
            (m, var)
        };
        let ((a, va), (b, vb)) = (stats(&peaks[..n3]), stats(&peaks[peaks.len() - n3..]));
        let scale = a.abs().max(b.abs());
        let change = if scale > 0.0 { (b - a) / scale } else { 0.0 };
        let se = ((va + vb) / n3 as f64).sqrt();
        let stationary = !(change.abs() > TREND_CHANGE && (b - a).abs() > TREND_SIGMAS * se);
        Some(SpanTrend {
            quantity: quantity.to_string(),
            unit: unit.to_string(),
            span_peaks: peaks,
            first_third_mean: a,
            last_third_mean: b,
            change_pct: 100.0 * change,
            standard_error: se,
            stationary,
        })
    }

    /// One line saying what moved, for the report and stderr.
    pub fn warning(&self, span: f64) -> String {
        let u = &self.unit;
        format!(
            "window not stationary: the per-span peak {} {} {} -> {} {u} over its {} spans of {} m (mean of the first third {} {u}, of the last {} {u}, {:+.0} %): its statistics depend on the window's length",
            self.quantity,
            if self.last_third_mean > self.first_third_mean { "grows" } else { "falls" },
            sig4(self.span_peaks[0]),
            sig4(self.span_peaks[self.span_peaks.len() - 1]),
            self.span_peaks.len(),
            crate::io::num(span),
            sig4(self.first_third_mean),
            sig4(self.last_third_mean),
            self.change_pct
        )
    }

    /// The change in a few words, for a figure: `rail uplift 6.485 -> 14.58 mm (+42 %)`.
    pub fn short(&self) -> String {
        format!(
            "{} {} -> {} {} ({:+.0} %)",
            self.quantity,
            sig4(self.span_peaks[0]),
            sig4(self.span_peaks[self.span_peaks.len() - 1]),
            self.unit,
            self.change_pct
        )
    }
}
