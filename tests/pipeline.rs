//! The atlas pipeline (host prepares chunk k+1 while the backend integrates chunk k): any chunk
//! size gives the same atlas, every chunk is timed, an error in any chunk stops the run, and
//! on a GPU the device's own time is measured.

mod common;

use std::cell::Cell;
use std::path::Path;

use pantoscope::atlas::{self, spec, CellResult, Shard};
use pantoscope::backend::{cpu::CpuBackend, Backend};
use pantoscope::rail::{kernel::RailSetup, stats::ContactStats};
use pantoscope::sim::{Accum, Batch, BatchBuilder, RunConfig};
use pantoscope::Precision;

/// The CPU backend in chunks of `chunk` variants, failing (as a lost device would) on the
/// integration numbered `fail_at`.
struct Chunked {
    cpu: CpuBackend,
    chunk: usize,
    fail_at: Option<usize>,
    runs: Cell<usize>,
}

impl Backend for Chunked {
    fn name(&self) -> String {
        self.cpu.name()
    }
    fn precision(&self) -> Precision {
        self.cpu.precision()
    }
    fn run(&self, batch: &Batch, cfg: &RunConfig) -> anyhow::Result<Vec<Accum>> {
        assert!(batch.len() <= self.chunk, "a batch of {} for chunks of {}", batch.len(), self.chunk);
        self.runs.set(self.runs.get() + 1);
        if Some(self.runs.get()) == self.fail_at {
            anyhow::bail!("device lost at integration {}", self.runs.get());
        }
        self.cpu.run(batch, cfg)
    }
    fn chunk_hint(&self) -> usize {
        self.chunk
    }
    fn run_rail(&self, setups: &[RailSetup]) -> anyhow::Result<Vec<ContactStats>> {
        self.cpu.run_rail(setups)
    }
}

fn chunked(chunk: usize, fail_at: Option<usize>) -> Chunked {
    Chunked { cpu: CpuBackend::new(Precision::F32), chunk, fail_at, runs: Cell::new(0) }
}

fn sweep(refine: Option<u32>) -> spec::Sweep {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/atlas-mu-a.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("count = 97", "count = 33")
        .replace("count = 21", "count = 9")
        .replace("t_s = 6.0", "t_s = 1.0");
    let mut s = spec::parse(&text, "atlas-mu-a (pipeline test)", path.parent()).unwrap();
    s.run.refine = refine;
    s
}

fn csv(s: &spec::Sweep, cells: &[CellResult]) -> String {
    atlas::csv_rows(s, cells)
}

#[test]
fn any_chunk_size_gives_the_same_atlas() {
    for refine in [None, Some(3)] {
        let s = sweep(refine);
        let (whole, _) = atlas::run(&s, Some(&chunked(1 << 20, None)), Shard::WHOLE, |_, _| {}).unwrap();
        let mut calls = Vec::new();
        let (small, t) = atlas::run(&s, Some(&chunked(7, None)), Shard::WHOLE, |d, n| calls.push((d, n))).unwrap();
        assert_eq!(csv(&s, &whole), csv(&s, &small), "refine {refine:?}: chunks of 7 change the atlas");
        let integrated: usize = t.chunks.iter().map(|c| c.variants).sum();
        let expected = match refine {
            None => whole.iter().filter(|c| c.outcome.is_some()).count(),
            Some(_) => whole.iter().filter(|c| c.resolution.is_some_and(|r| !r.inferred())).count(),
        };
        assert_eq!(integrated, expected, "refine {refine:?}: every integrated cell in one timed chunk");
        assert!(t.chunks.len() >= expected / 7, "refine {refine:?}: {} chunks", t.chunks.len());
        assert!(t.chunks.iter().all(|c| c.variants <= 7 && c.integrate_s >= 0.0 && c.stall_s >= 0.0));
        assert_eq!(t.nonlinear_s, t.chunks.iter().map(|c| c.integrate_s).sum::<f64>());
        assert!(t.wall_s > 0.0 && t.device_s.is_none(), "the CPU measures no device time");
        assert_eq!(calls.last(), Some(&(s.cells(), s.cells())), "progress ends at the total");
        assert!(calls.windows(2).all(|w| w[0].0 <= w[1].0), "progress only goes forward");
    }
}

#[test]
fn a_failing_chunk_stops_the_run_with_its_error() {
    for refine in [None, Some(3)] {
        let s = sweep(refine);
        let b = chunked(16, Some(3));
        let e = atlas::run(&s, Some(&b), Shard::WHOLE, |_, _| {}).unwrap_err();
        assert!(format!("{e:#}").contains("device lost at integration 3"), "refine {refine:?}: {e:#}");
        assert_eq!(b.runs.get(), 3, "refine {refine:?}: nothing integrated after the failure");
    }
}

#[test]
fn a_batch_built_in_pieces_is_the_batch_built_at_once() {
    let cfg = RunConfig::new(1.0, 1e-4);
    // Repeated plate stiffnesses share their systems (mu varies per variant): the dedup must
    // hold across pieces.
    let systems: Vec<_> = (0..20)
        .map(|i| {
            let m = common::ff().with("gamma", 0.5 + 0.1 * (i % 6) as f64).unwrap();
            m.with("mu", -1.2 + 0.05 * i as f64).unwrap().system().unwrap()
        })
        .collect();
    let once = Batch::from_systems(&systems, &cfg).unwrap();
    let mut b = BatchBuilder::default();
    for piece in systems.chunks(3) {
        b.append(Batch::from_systems(piece, &cfg).unwrap());
    }
    assert_eq!(b.len(), 20);
    let pieces = b.finish();
    assert_eq!(once.systems.len(), 6, "six distinct systems");
    assert_eq!(once, pieces);
}

#[test]
#[cfg_attr(
    pantoscope_no_gpu_driver,
    ignore = "no Vulkan driver on this machine: apt-get install mesa-vulkan-drivers libvulkan1 (bash .ci/run does), then cargo clean -p pantoscope"
)]
fn the_gpu_atlas_is_pipelined_and_timed_on_the_device() {
    let g = common::gpu();
    let s = sweep(None);
    let (cells, t) = atlas::run(&s, Some(&g), Shard::WHOLE, |_, _| {}).unwrap();
    assert_eq!(t.chunks.len(), 1, "{} cells fit one GPU chunk", cells.len());
    match (g.has_timestamps(), t.device_s) {
        (true, Some(d)) => {
            assert!(d > 0.0, "device time {d} s");
            // The device's time is part of the integration's wall time (allowing clock skew).
            assert!(d <= t.nonlinear_s * 1.1 + 1e-3, "device {d} s, integration {} s", t.nonlinear_s);
        }
        (false, None) => eprintln!("{}: no timestamp queries; device time not measured", g.name()),
        (has, d) => panic!("timestamps {has} but device time {d:?}"),
    }
}
