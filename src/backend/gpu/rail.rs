//! The rail kernel on the GPU: `shaders/rail.wgsl`, f32, one variant per invocation, the same
//! algorithm as [`crate::rail::kernel`]. Runs are split into dispatches sized from
//! lavapipe's loop budget (see the shader's header); every lane counts its steps and a short
//! lane is an error, never a result.

use anyhow::Result;
use bytemuck::{Pod, Zeroable};

use super::{failed, GpuBackend, GpuError, WORKGROUP};
use crate::rail::kernel::{seen_max, RailSetup, EXTREMUM_SENTINEL, MAX_PANTO_DOF};
use crate::rail::stats::{ContactStats, SignalStats};

/// `shaders/rail.wgsl` as compiled: `shaders/shared.wgsl` prepended.
pub const RAIL_SHADER_SOURCE: &str =
    concat!(include_str!("../../../shaders/shared.wgsl"), include_str!("../../../shaders/rail.wgsl"));

/// Loop iterations lavapipe allows one invocation per dispatch (65535), with a margin.
const LOOP_BUDGET: u64 = 50_000;

/// `Params` in rail.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct RailParams {
    pub n_var: u32,
    pub n_modes: u32,
    pub pitch: u32,
    pub step_count: u32,
}

/// `RailVar` in rail.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct RailVarGpu {
    pub a_k: [f32; 64],
    pub a_c: [f32; 64],
    pub m_g: [f32; 8],
    pub m_h: [f32; 8],
    pub g: [f32; 8],
    pub h: [f32; 8],
    pub filt: [f32; 10],
    pub np: u32,
    pub ns: u32,
    pub steps: u32,
    pub win0: u32,
    pub win1: u32,
    pub phi_hat: f32,
    pub k_x: f32,
    pub speed: f32,
    pub k_class: f32,
    pub c_class: f32,
    pub y_static: f32,
    pub f_static: f32,
    pub alpha: f32,
    pub beta: f32,
    pub mu_abs: f32,
    pub str_a: f32,
    pub inv_vs: f32,
    pub eps2: f32,
    pub v_base: f32,
    pub f_x_static: f32,
    pub e_v: f32,
    pub irr_amp: f32,
    pub irr_k: f32,
    pub dt: f32,
    pub span: f32,
    pub _pad0: f32,
}

/// `Lane` in rail.wgsl: pantograph state, filter state, statistics.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct RailLaneGpu {
    pub d: [f32; 8],
    pub dd: [f32; 8],
    pub filt_z: [f32; 4],
    pub steps_done: u32,
    pub non_finite: u32,
    pub n: u32,
    pub loss: u32,
    pub sum: f32,
    pub sum2: f32,
    pub min_f: f32,
    pub max_f: f32,
    pub fsum: f32,
    pub fsum2: f32,
    pub fmin: f32,
    pub fmax: f32,
    pub upl_sup: f32,
    pub upl_con: f32,
    pub sum_c: f32,
    pub sum2_c: f32,
    pub fsum_c: f32,
    pub fsum2_c: f32,
    pub _pad0: f32,
    pub _pad1: f32,
}

impl From<&RailSetup> for RailVarGpu {
    fn from(s: &RailSetup) -> Self {
        let np = s.np;
        let mat = |m: &[f64]| -> [f32; 64] {
            std::array::from_fn(|k| {
                let (r, c) = (k / 8, k % 8);
                if r < np && c < np {
                    m[r * np + c] as f32
                } else {
                    0.0
                }
            })
        };
        let vec8 = |v: &[f64]| -> [f32; 8] { std::array::from_fn(|i| v.get(i).map_or(0.0, |x| *x as f32)) };
        let f = &s.filter;
        let b = &s.beam;
        RailVarGpu {
            a_k: mat(&s.a_k),
            a_c: mat(&s.a_c),
            m_g: vec8(&s.m_g),
            m_h: vec8(&s.m_h),
            g: vec8(&s.g),
            h: vec8(&s.h),
            filt: [f[0].b0, f[0].b1, f[0].b2, f[0].a1, f[0].a2, f[1].b0, f[1].b1, f[1].b2, f[1].a1, f[1].a2]
                .map(|x| x as f32),
            np: np as u32,
            ns: b.geometry.n_spans as u32,
            steps: s.steps as u32,
            win0: s.window.0 as u32,
            win1: s.window.1 as u32,
            phi_hat: b.phi_hat as f32,
            k_x: b.k_x as f32,
            speed: s.speed as f32,
            k_class: b.k_class as f32,
            c_class: b.c_class as f32,
            y_static: (s.f_static / s.alpha) as f32,
            f_static: s.f_static as f32,
            alpha: s.alpha as f32,
            beta: s.beta as f32,
            mu_abs: s.mu_abs as f32,
            str_a: s.stribeck_a as f32,
            inv_vs: (1.0 / s.stribeck_v) as f32,
            eps2: (s.v_eps * s.v_eps) as f32,
            v_base: s.v_base as f32,
            f_x_static: s.f_x_static as f32,
            e_v: (-s.speed / s.stribeck_v).exp() as f32,
            irr_amp: s.irr_amp as f32,
            irr_k: s.irr_k as f32,
            dt: s.dt as f32,
            span: b.geometry.span_m as f32,
            _pad0: 0.0,
        }
    }
}

fn initial_lane() -> RailLaneGpu {
    let mut l = RailLaneGpu::zeroed();
    let big = EXTREMUM_SENTINEL as f32;
    (l.min_f, l.fmin, l.upl_sup, l.upl_con) = (big, big, -big, -big);
    (l.max_f, l.fmax) = (-big, -big);
    l
}

/// Loop iterations of one step in the shader (an upper bound: every loop counted with one
/// more iteration than it runs, for its exit test), for the dispatch size. Per stage: zeroing
/// and folding the residue sums (2 x 2Ns), pass A (N/8 blocks), pass B (N/8 blocks of 8), the
/// pantograph (np^2 + 2 np).
pub fn loop_iterations_per_step(n_modes: usize, n_spans: usize, np: usize) -> u64 {
    let (n8, p2) = (n_modes.div_ceil(8) as u64, 2 * n_spans as u64);
    let np = np as u64;
    let stage = 2 * (p2 + 1) + (n8 + 1) + n8 * 9 + 1 + np * (np + 1) + 3 * (np + 1);
    4 * stage + n_spans as u64 + 2
}

fn stats_of(l: &RailLaneGpu, shift: f64) -> ContactStats {
    let n = l.n.max(1) as f64;
    let seen = |v: f32| seen_max(v as f64);
    ContactStats {
        raw: SignalStats::from_sums(n, shift, l.sum as f64, l.sum2 as f64, l.min_f as f64, l.max_f as f64),
        filtered: SignalStats::from_sums(n, shift, l.fsum as f64, l.fsum2 as f64, l.fmin as f64, l.fmax as f64),
        contact_loss_pct: 100.0 * l.loss as f64 / n,
        uplift_at_support_m: seen(l.upl_sup),
        uplift_at_contact_m: seen(l.upl_con),
        samples: l.n as u64,
        non_finite: l.non_finite != 0,
    }
}

impl GpuBackend {
    /// Integrate rail runs; all setups in one call must share the mode count (the state layout).
    pub fn run_rail_setups(&self, setups: &[RailSetup]) -> Result<Vec<ContactStats>> {
        let mut out = vec![None; setups.len()];
        let mut counts: Vec<usize> = setups.iter().map(|s| s.n_modes()).collect();
        counts.sort_unstable();
        counts.dedup();
        for n_modes in counts {
            let idx: Vec<usize> = (0..setups.len()).filter(|&i| setups[i].n_modes() == n_modes).collect();
            let group: Vec<&RailSetup> = idx.iter().map(|&i| &setups[i]).collect();
            let res = pollster::block_on(self.run_rail_group(&group, n_modes))?;
            for (i, r) in idx.into_iter().zip(res) {
                out[i] = Some(r);
            }
        }
        Ok(out.into_iter().map(|r| r.expect("every setup is in one group")).collect())
    }

    async fn run_rail_group(&self, setups: &[&RailSetup], n_modes: usize) -> Result<Vec<ContactStats>> {
        if setups.iter().any(|s| s.np > MAX_PANTO_DOF || s.steps >= u32::MAX as u64) {
            return Err(GpuError::Limits {
                what: "a rail setup".into(),
                limit: format!("{MAX_PANTO_DOF} pantograph DOFs, 2^32 steps in the GPU kernel"),
            }
            .into());
        }
        let state_per_var = (3 * n_modes * 8) as u64;
        let binding = self.limits.max_storage_buffer_binding_size.min(self.limits.max_buffer_size);
        let chunk = ((binding / state_per_var.max(1)) as usize).min(self.max_lanes_per_chunk).clamp(1, 1 << 20);
        let mut out = Vec::with_capacity(setups.len());
        for group in setups.chunks(chunk) {
            out.extend(self.run_rail_chunk(group, n_modes).await?);
        }
        Ok(out)
    }

    async fn run_rail_chunk(&self, setups: &[&RailSetup], n_modes: usize) -> Result<Vec<ContactStats>> {
        let n = setups.len();
        let vars: Vec<RailVarGpu> = setups.iter().map(|s| RailVarGpu::from(*s)).collect();
        let mut tables = vec![[0f32; 2]; n_modes * n];
        for (v, s) in setups.iter().enumerate() {
            for m in 0..n_modes {
                tables[m * n + v] = [s.beam.omega2[m] as f32, s.beam.damp[m] as f32];
            }
        }
        let lanes: Vec<RailLaneGpu> = (0..n).map(|_| initial_lane()).collect();
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let var_buf = self.storage("rail vars", bytemuck::cast_slice(&vars));
        let table_buf = self.storage("rail tables", bytemuck::cast_slice(&tables));
        let state_buf = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("rail state"),
            size: (3 * n_modes * n * 8) as u64,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        let lane_bytes = (n * std::mem::size_of::<RailLaneGpu>()) as u64;
        let lane_buf = self.storage("rail lanes", bytemuck::cast_slice(&lanes));
        let readback = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("rail readback"),
            size: lane_bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let params_buf = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("rail params"),
            size: std::mem::size_of::<RailParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = self.rail_pipeline.get_bind_group_layout(0);
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("rail"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: params_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: var_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: table_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: state_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 4, resource: lane_buf.as_entire_binding() },
            ],
        });
        if let Some(e) = oom.pop().await {
            return Err(GpuError::OutOfMemory {
                what: format!("{n} rail runs of {n_modes} modes"),
                message: e.to_string(),
            }
            .into());
        }
        if let Some(e) = scope.pop().await {
            return Err(failed("buffer setup for rail runs", e).into());
        }
        // The state buffer starts at zero (the rail at rest): wgpu zero-initialises buffers.
        let per_step =
            setups.iter().map(|s| loop_iterations_per_step(n_modes, s.beam.geometry.n_spans, s.np)).max().unwrap_or(1);
        let step_count = (LOOP_BUDGET / per_step).max(1) as u32;
        let total = setups.iter().map(|s| s.steps + 1).max().unwrap_or(0);
        let groups = (n as u32).div_ceil(WORKGROUP);
        let max_x = self.limits.max_compute_workgroups_per_dimension;
        let (gx, gy) = if groups <= max_x { (groups, 1) } else { (max_x, groups.div_ceil(max_x)) };
        let p = RailParams { n_var: n as u32, n_modes: n_modes as u32, pitch: gx * WORKGROUP, step_count };
        self.queue.write_buffer(&params_buf, 0, bytemuck::bytes_of(&p));
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut done = 0u64;
        while done < total {
            let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("rail") });
            // Several dispatches per submit: the uniform does not change between them.
            for _ in 0..16 {
                if done >= total {
                    break;
                }
                let mut pass = enc
                    .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("rail"), timestamp_writes: None });
                pass.set_pipeline(&self.rail_pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(gx, gy, 1);
                done += step_count as u64;
            }
            if done >= total {
                enc.copy_buffer_to_buffer(&lane_buf, 0, &readback, 0, lane_bytes);
            }
            self.queue.submit([enc.finish()]);
            self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| failed("poll", e))?;
        }
        if let Some(e) = scope.pop().await {
            return Err(GpuError::Failed {
                stage: "rail integration",
                on: format!(" on {}", self.info.name),
                message: e.to_string(),
            }
            .into());
        }
        let lanes: Vec<RailLaneGpu> = self.read_back(&readback, n).await?;
        if let Some((i, (l, s))) = lanes
            .iter()
            .zip(setups)
            .enumerate()
            .find(|(_, (l, s))| l.non_finite == 0 && l.steps_done as u64 != s.steps + 1)
        {
            return Err(GpuError::ShortRun {
                device: self.info.name.clone(),
                what: format!("rail run {i}"),
                done: l.steps_done as u64,
                steps: s.steps + 1,
            }
            .into());
        }
        Ok(lanes.iter().zip(setups).map(|(l, s)| stats_of(l, s.f_static)).collect())
    }
}
