//! The machine's own floating-point peak, measured: independent FMA chains on every thread,
//! at 256 bits (AVX2) and 512 bits (AVX-512 where present), the two widths the CPU kernel is
//! compiled for. The fraction of peak a kernel reaches is its useful
//! FLOP rate over this, both measured in one run: no clock or core count taken on trust.

use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

/// Measured f32 FMA peaks of this machine, all threads (GFLOP/s, a multiply-add counted as two).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Peak {
    pub threads: usize,
    /// 256-bit FMA; None without AVX2 + FMA.
    pub avx2_f32_gflops: Option<f64>,
    /// 512-bit FMA; None without AVX-512F.
    pub avx512_f32_gflops: Option<f64>,
}

impl Peak {
    /// The peak at a kernel's vector width (bits): f64 runs at half the f32 rate.
    pub fn kernel_gflops(&self, simd_bits: u32, f64: bool) -> Option<f64> {
        let g = match simd_bits {
            256 => self.avx2_f32_gflops,
            512 => self.avx512_f32_gflops,
            _ => None,
        };
        g.map(|g| if f64 { g / 2.0 } else { g })
    }
}

/// Independent accumulator chains: enough to cover FMA latency (4-5 cycles) on two pipes.
const CHAINS: usize = 12;

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn chains_avx2(iters: u64) -> f32 {
    use std::arch::x86_64::*;
    let a = _mm256_set1_ps(std::hint::black_box(0.999_999));
    let b = _mm256_set1_ps(std::hint::black_box(1e-7));
    let mut acc = [_mm256_set1_ps(1.0); CHAINS];
    for _ in 0..iters {
        for c in acc.iter_mut() {
            *c = _mm256_fmadd_ps(*c, a, b);
        }
    }
    let mut out = [0.0f32; 8];
    let sum = acc.iter().fold(_mm256_setzero_ps(), |s, &c| _mm256_add_ps(s, c));
    _mm256_storeu_ps(out.as_mut_ptr(), sum);
    out.iter().sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn chains_avx512(iters: u64) -> f32 {
    use std::arch::x86_64::*;
    let a = _mm512_set1_ps(std::hint::black_box(0.999_999));
    let b = _mm512_set1_ps(std::hint::black_box(1e-7));
    let mut acc = [_mm512_set1_ps(1.0); CHAINS];
    for _ in 0..iters {
        for c in acc.iter_mut() {
            *c = _mm512_fmadd_ps(*c, a, b);
        }
    }
    _mm512_reduce_add_ps(acc.iter().fold(_mm512_setzero_ps(), |s, &c| _mm512_add_ps(s, c)))
}

/// GFLOP/s of `f` (CHAINS x `lanes` FMAs an iteration) on every rayon thread at once, best of
/// three runs of about 0.2 s.
fn measure(lanes: usize, f: unsafe fn(u64) -> f32) -> f64 {
    let threads = rayon::current_num_threads();
    let iters: u64 = 20_000_000;
    (0..3)
        .map(|_| {
            let t = Instant::now();
            // SAFETY: callers pass a function whose target features were detected.
            let sink: f32 = (0..threads).into_par_iter().map(|_| unsafe { f(iters) }).sum();
            std::hint::black_box(sink);
            let flops = threads as f64 * iters as f64 * (CHAINS * lanes * 2) as f64;
            flops / t.elapsed().as_secs_f64() / 1e9
        })
        .fold(0.0, f64::max)
}

/// Measure the peaks (about 1-2 s).
pub fn measure_peak() -> Peak {
    #[allow(unused_mut)]
    let mut p = Peak { threads: rayon::current_num_threads(), avx2_f32_gflops: None, avx512_f32_gflops: None };
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            p.avx2_f32_gflops = Some(measure(8, chains_avx2));
        }
        if std::arch::is_x86_feature_detected!("avx512f") {
            p.avx512_f32_gflops = Some(measure(16, chains_avx512));
        }
    }
    p
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_peak_is_measured_where_the_cpu_has_fma() {
        let p = super::measure_peak();
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            let g = p.avx2_f32_gflops.expect("avx2 measured");
            assert!(g.is_finite() && g > 0.0, "{g}");
        }
        assert!(p.threads >= 1);
    }
}
