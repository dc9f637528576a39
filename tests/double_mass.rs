//! The double-mass preset: fitted to frame-flutter's FRF below 30 Hz, but blind to the frame mode
//! and to friction flutter (it has no horizontal DOF).

use pantoscope::linear::{self, frf::log_frequencies, Boundary, BoundaryOptions, FrfConfig, Side};
use pantoscope::model::preset;

#[test]
fn frf_matches_frame_flutter_below_30_hz_except_the_frame_mode() {
    let dm = preset::load("double-mass").unwrap().system().unwrap();
    let ff = preset::load("frame-flutter").unwrap().system().unwrap();
    let freqs = log_frequencies(0.5, 30.0, 400);
    let a = linear::frf(&dm, FrfConfig::Free, &freqs).unwrap();
    let b = linear::frf(&ff, FrfConfig::Free, &freqs).unwrap();
    let diff: Vec<(f64, f64)> =
        a.iter().zip(&b).map(|(x, y)| (x.frequency_hz, 20.0 * (x.magnitude / y.magnitude).log10())).collect();
    let rms = |pred: &dyn Fn(f64) -> bool| {
        let v: Vec<f64> = diff.iter().filter(|d| pred(d.0)).map(|d| d.1 * d.1).collect();
        (v.iter().sum::<f64>() / v.len() as f64).sqrt()
    };
    let all = rms(&|_| true);
    let outside = rms(&|f| !(7.0..16.0).contains(&f));
    let frame_band = rms(&|f| (7.0..16.0).contains(&f));
    assert!(all < 2.5, "rms FRF error below 30 Hz: {all:.2} dB");
    assert!(outside < 2.0, "rms FRF error outside the frame-mode band: {outside:.2} dB");
    assert!(frame_band > outside, "the misfit sits at the frame mode: {frame_band:.2} vs {outside:.2} dB");
    let peaks: Vec<f64> = linear::find_peaks(&a, 0.05).iter().map(|p| p.frequency_hz).collect();
    assert!(peaks.iter().all(|f| !(8.0..15.0).contains(f)), "no ~11 Hz frame peak: {peaks:?}");
}

#[test]
fn double_mass_cannot_flutter() {
    let m = preset::load("double-mass").unwrap();
    for side in [Side::Kb, Side::Kf] {
        let b = linear::boundary(&m, side, BoundaryOptions::default()).unwrap();
        assert!(matches!(b, Boundary::StableTo { .. }), "{side:?}: {b:?}");
    }
}
