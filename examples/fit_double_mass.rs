//! Derives `presets/double-mass.toml`: the two-mass (head over frame) parameters whose free
//! vertical accelerance at the strip best matches frame-flutter's below 30 Hz, in dB, least
//! squares. Run: `cargo run --release --example fit_double_mass`.

use pantoscope::fit::least_squares;
use pantoscope::linear::frf::{frf, log_frequencies, FrfConfig};
use pantoscope::model::preset;

const KEYS: [&str; 6] =
    ["m_head_kg", "m_frame_kg", "k_head_n_per_m", "c_head_n_s_per_m", "k_frame_n_per_m", "c_frame_n_s_per_m"];

fn main() {
    let target = preset::load("frame-flutter").expect("bundled preset");
    let base = preset::load("double-mass").expect("bundled preset");
    let freqs = log_frequencies(0.5, 30.0, 200);
    let reference = frf(&target.system().unwrap(), FrfConfig::Free, &freqs).unwrap();
    let db = |m: f64| 20.0 * m.log10();
    let residuals = |lp: &[f64]| -> Vec<f64> {
        let mut m = base.clone();
        for (k, v) in KEYS.iter().zip(lp) {
            if m.params.set(k, v.exp()).is_err() {
                return vec![f64::NAN; freqs.len()];
            }
        }
        let Ok(sys) = m.system() else { return vec![f64::NAN; freqs.len()] };
        let h = frf(&sys, FrfConfig::Free, &freqs).unwrap();
        h.iter().zip(&reference).map(|(a, b)| db(a.magnitude) - db(b.magnitude)).collect()
    };
    let x0: Vec<f64> = KEYS.iter().map(|k| base.params.get(k).ln()).collect();
    let fit = least_squares(residuals, &x0);
    let rms = (fit.cost / fit.residuals as f64).sqrt();
    println!("# fitted over 0.5-30 Hz, {} points: rms {:.2} dB, converged {}", fit.residuals, rms, fit.converged);
    for (k, v) in KEYS.iter().zip(&fit.params) {
        println!("{k} = {:.6e}", v.exp());
    }
}
