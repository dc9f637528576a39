use pantoscope::backend::{cpu::CpuBackend, gpu::GpuBackend, Backend, Precision};
use pantoscope::model::preset;
use pantoscope::sim::{classify, Batch, RunConfig};
fn main() {
    let m = preset::load("frame-flutter").unwrap();
    let mus = [-0.9, -0.3, 0.9, -0.8, -0.72, -0.69];
    let systems: Vec<_> = mus.iter().map(|&mu| m.with("mu", mu).unwrap().system().unwrap()).collect();
    let cfg = RunConfig::default();
    let batch = Batch::from_systems(&systems, &cfg).unwrap();
    let g = GpuBackend::new(true).unwrap();
    println!("{}", g.name());
    for b in [Box::new(g) as Box<dyn Backend>, Box::new(CpuBackend::new(Precision::F32))] {
        let t = std::time::Instant::now();
        let acc = b.run(&batch, &cfg).unwrap();
        println!("{} {:.2}s", b.name(), t.elapsed().as_secs_f64());
        for (mu, a) in mus.iter().zip(&acc) {
            let o = classify(a, &cfg);
            println!(
                "mu={mu}: {:?} growth {:.3} loss {:.3} f {:.3} peak {:.1} gap {:.3}mm mu_est {:.4} first {:.3} ev {}",
                o.class,
                o.growth_rate_per_s,
                o.contact_loss_fraction,
                o.frequency_hz,
                o.peak_contact_force_n,
                o.largest_gap_m * 1e3,
                o.mu_estimate,
                o.first_contact_loss_s,
                o.events
            );
        }
    }
}
