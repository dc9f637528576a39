//! GPU backend: wgpu compute with `shaders/integrate.wgsl`, f32, one variant per invocation.
//!
//! The pipeline, the system buffer and chunk-sized variant/lane buffers are built once per
//! run and reused across chunks; a batch larger than the device's binding limits is split into
//! chunks, and a long run into dispatches of [`STEPS_PER_DISPATCH`] steps (display watchdogs).
//! Every GPU error is caught by error scopes and returned, never only logged: a failed dispatch
//! must not read back the initial state as if it were a result.

pub mod rail;

use std::sync::mpsc;

use anyhow::Result;
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::{Backend, Precision};
use crate::sim::kernel::ENVELOPE_FLOOR;
use crate::sim::{Accum, Batch, RunConfig, SysData, VarData, MAX_DOF};

/// `shaders/integrate.wgsl` as compiled: `shaders/shared.wgsl` prepended.
pub const SHADER_SOURCE: &str =
    concat!(include_str!("../../shaders/shared.wgsl"), include_str!("../../shaders/integrate.wgsl"));
/// Invocations per workgroup of every kernel (`WORKGROUP_SIZE` in `shaders/shared.wgsl`).
pub const WORKGROUP: u32 = 64;

/// Every constant of `shaders/shared.wgsl` with the Rust definition it mirrors (as f64);
/// `tests/shaders.rs` checks that the two lists are equal.
pub const SHARED_CONSTANTS: &[(&str, f64)] = {
    use crate::rail::kernel as rk;
    use crate::sim::kernel as sk;
    use crate::sim::limits as sl;
    &[
        ("SEPARATED", sk::SEPARATED as f64),
        ("CONTACT", sk::CONTACT as f64),
        ("MAX_EVENTS_PER_STEP", sk::MAX_EVENTS_PER_STEP as f64),
        ("WORKGROUP_SIZE", WORKGROUP as f64),
        ("BLOWUP_PENETRATION_M", sl::BLOWUP_PENETRATION_M),
        ("BLOWUP_PENETRATION_RATE_M_PER_S", sl::BLOWUP_PENETRATION_RATE_M_PER_S),
        ("HERMITE_HALVINGS", sl::HERMITE_HALVINGS as f64),
        ("SWITCH_PROBE_OFFSET", sl::SWITCH_PROBE_OFFSET),
        ("RAIL_DIVERGED_FORCE_N", rk::DIVERGED_FORCE_N),
        ("RAIL_DIVERGED_DISPLACEMENT_M", rk::DIVERGED_DISPLACEMENT_M),
        ("RAIL_PATTERN_SLOTS", (2 * crate::rail::MAX_SPANS) as f64),
        ("RAIL_MAX_PANTO_DOF", rk::MAX_PANTO_DOF as f64),
        ("TAU", std::f64::consts::TAU),
    ]
};

/// The WGSL files and the sources the host compiles from them, for validation in tests.
pub const SHADERS: &[(&str, &str)] = &[
    ("shared.wgsl", include_str!("../../shaders/shared.wgsl")),
    ("integrate.wgsl", SHADER_SOURCE),
    ("rail.wgsl", rail::RAIL_SHADER_SOURCE),
];
/// Steps per dispatch: short enough for display watchdogs, long enough to amortise submits.
pub const STEPS_PER_DISPATCH: u32 = 2000;

/// What can go wrong on the GPU path. None of these is an input error: the machine lacks a
/// device, the device refuses, or the driver misbehaves.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no GPU adapter found (no Vulkan/Metal/DX12/GL driver answered): use --backend cpu, or install a driver (Mesa's lavapipe gives a software one)")]
    NoAdapter,
    #[error("no hardware GPU adapter found (seen: {seen}); a software adapter is used only with --allow-software-gpu, or use --backend cpu")]
    SoftwareOnly { seen: String },
    #[error("the gpu backend computes in f32 only (WGSL has no portable f64): use --precision f32 or --backend cpu")]
    F64Unsupported,
    #[error("cannot open GPU device {device}: {message}")]
    DeviceOpen { device: String, message: String },
    #[error("the integration shaders failed to build on {device}: {message}")]
    ShaderBuild { device: String, message: String },
    #[error("{what} exceed the device's limits: {limit}")]
    Limits { what: String, limit: String },
    #[error("GPU out of memory allocating {what}: {message}")]
    OutOfMemory { what: String, message: String },
    #[error("GPU {stage} failed{on}: {message}")]
    Failed { stage: &'static str, on: String, message: String },
    #[error("the GPU driver on {device} stopped {what} after {done} of {steps} steps without an error: its results would be wrong; use --backend cpu")]
    ShortRun { device: String, what: String, done: u64, steps: u64 },
}

fn failed(stage: &'static str, message: impl std::fmt::Display) -> GpuError {
    GpuError::Failed { stage, on: String::new(), message: message.to_string() }
}

/// `Params` in the shader.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuParams {
    pub n_lanes: u32,
    pub pitch: u32,
    pub step_begin: u32,
    pub step_count: u32,
    pub eval_begin: u32,
    pub window_steps: u32,
    pub skip_windows: u32,
    pub bisect_iters: u32,
    pub _n_dof: u32,
    pub dt: f32,
    pub floor: f32,
    pub _pad: u32,
}

/// `V8` in the shader: a padded 8-vector as two vec4.
pub type GpuV8 = [f32; 8];
/// `M8` in the shader: four column-major 4x4 blocks [b00, b01, b10, b11].
pub type GpuM8 = [f32; 64];

/// `Sys` in the shader.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuSys {
    pub ak: GpuM8,
    pub ac: GpuM8,
    pub mg: GpuV8,
    pub mh: GpuV8,
    pub g: GpuV8,
    pub h: GpuV8,
    pub jxk: GpuV8,
    pub jxc: GpuV8,
    pub jzk: GpuV8,
    pub jzc: GpuV8,
    pub jx_mg: f32,
    pub jx_mh: f32,
    pub jz_mg: f32,
    pub jz_mh: f32,
}

/// `Var` in the shader.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuVar {
    pub sys: u32,
    pub alpha: f32,
    pub beta: f32,
    /// Static contact force alpha y_s.
    pub f_cs: f32,
    /// Static friction factor mu_k(V) sgn(v_base).
    pub s0: f32,
    pub v_base: f32,
    pub mu_abs: f32,
    pub eps2: f32,
    pub str_a: f32,
    pub inv_vs: f32,
    pub e_v: f32,
    pub wire_amp: f32,
    pub wire_w: f32,
    pub y_static: f32,
    pub dip_depth: f32,
    pub dip_t0: f32,
    pub dip_w: f32,
    pub _pad0: f32,
    pub _pad1: f32,
    pub _pad2: f32,
    pub probe: [f32; 8],
}

/// `Lane` in the shader: the state and the accumulators.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuLane {
    pub q: [f32; 8],
    pub qd: [f32; 8],
    pub mode: u32,
    pub status: u32,
    pub events: u32,
    pub samples: u32,
    pub armed: u32,
    pub cross0: u32,
    pub cross1: u32,
    pub first_loss: f32,
    pub win_max: f32,
    pub win_pos: f32,
    pub win_neg: f32,
    pub prev_win_max: f32,
    pub prev_pos: f32,
    pub prev_neg: f32,
    pub reg0: f32,
    pub reg1: f32,
    pub reg2: f32,
    pub reg3: f32,
    pub reg4: f32,
    pub first_win_max: f32,
    pub loss_time: f32,
    pub peak_fc: f32,
    pub max_gap: f32,
    pub sum_fx: f32,
    pub sum_fz: f32,
    pub d_prev: f32,
    pub t_first0: f32,
    pub t_first1: f32,
    pub t_last0: f32,
    pub t_last1: f32,
    /// Steps this lane has completed: the host checks that none was skipped.
    pub steps_done: u32,
    pub t_zero: f32,
}

fn f32s<const N: usize>(v: &[f64]) -> [f32; N] {
    std::array::from_fn(|i| v[i] as f32)
}

impl From<&SysData> for GpuSys {
    fn from(s: &SysData) -> Self {
        // Block b = (r, c) of rows 4r.., cols 4c.., column-major inside the block.
        let flat = |m: &[[f64; MAX_DOF]; MAX_DOF]| -> GpuM8 {
            std::array::from_fn(|k| {
                let (b, e) = (k / 16, k % 16);
                let (r, c) = (b / 2, b % 2);
                let (col, row) = (e / 4, e % 4);
                m[4 * r + row][4 * c + col] as f32
            })
        };
        GpuSys {
            ak: flat(&s.ak),
            ac: flat(&s.ac),
            mg: f32s(&s.mg),
            mh: f32s(&s.mh),
            g: f32s(&s.g),
            h: f32s(&s.h),
            jxk: f32s(&s.jxk),
            jxc: f32s(&s.jxc),
            jzk: f32s(&s.jzk),
            jzc: f32s(&s.jzc),
            jx_mg: s.jx_mg as f32,
            jx_mh: s.jx_mh as f32,
            jz_mg: s.jz_mg as f32,
            jz_mh: s.jz_mh as f32,
        }
    }
}

impl From<&VarData> for GpuVar {
    fn from(v: &VarData) -> Self {
        GpuVar {
            sys: v.sys,
            alpha: v.alpha as f32,
            beta: v.beta as f32,
            f_cs: v.f_cs() as f32,
            s0: v.s0() as f32,
            v_base: v.v_base as f32,
            mu_abs: v.mu_abs as f32,
            eps2: (v.v_eps * v.v_eps) as f32,
            str_a: v.stribeck_a as f32,
            inv_vs: (1.0 / v.stribeck_v) as f32,
            e_v: v.e_v() as f32,
            wire_amp: v.wire_amp as f32,
            wire_w: v.wire_w() as f32,
            y_static: v.y_static as f32,
            dip_depth: v.dip_depth as f32,
            dip_t0: v.dip_t0 as f32,
            dip_w: v.dip_w as f32,
            _pad0: 0.0,
            _pad1: 0.0,
            _pad2: 0.0,
            probe: f32s(&v.probe),
        }
    }
}

/// The lane a variant starts with: its initial state, in contact or not, accumulators empty.
fn initial_lane(v: &VarData, s: &SysData) -> GpuLane {
    let mut lane = GpuLane::zeroed();
    lane.q = f32s(&v.q0);
    lane.qd = f32s(&v.qd0);
    // Initial contact state (the state is the deviation from q_s), evaluated in f32 as the CPU
    // f32 path does.
    let mut y = v.y_static as f32;
    for i in 0..MAX_DOF {
        y += s.g[i] as f32 * lane.q[i];
    }
    lane.mode = u32::from(y > 0.0);
    lane.first_loss = -1.0;
    lane.max_gap = f32::NEG_INFINITY;
    lane
}

fn accum(l: &GpuLane) -> Accum {
    Accum {
        status: l.status,
        first_loss_t: l.first_loss as f64,
        events: l.events,
        reg: [l.reg0, l.reg1, l.reg2, l.reg3, l.reg4].map(|x| x as f64),
        first_win_max: l.first_win_max as f64,
        last_win_max: l.prev_win_max as f64,
        loss_time: l.loss_time as f64,
        peak_fc: l.peak_fc as f64,
        max_gap: l.max_gap as f64,
        sum_fx: l.sum_fx as f64,
        sum_fz: l.sum_fz as f64,
        samples: l.samples,
        crossings: [l.cross0, l.cross1],
        t_first_cross: [l.t_first0 as f64, l.t_first1 as f64],
        t_last_cross: [l.t_last0 as f64, l.t_last1 as f64],
    }
}

/// A wgpu device with the integration pipeline.
pub struct GpuBackend {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::ComputePipeline,
    rail_pipeline: wgpu::ComputePipeline,
    info: wgpu::AdapterInfo,
    limits: wgpu::Limits,
    /// Largest lane count per chunk (set from the limits; lowered in tests to force chunking).
    pub max_lanes_per_chunk: usize,
    /// Nanoseconds per timestamp tick, where the device takes timestamp queries.
    timestamp_period_ns: Option<f64>,
}

fn is_software(info: &wgpu::AdapterInfo) -> bool {
    info.device_type == wgpu::DeviceType::Cpu
}

impl GpuBackend {
    /// Open the best adapter: a hardware GPU, or a software one (lavapipe) only if allowed.
    pub fn new(allow_software: bool) -> Result<Self> {
        pollster::block_on(Self::new_async(allow_software))
    }

    async fn new_async(allow_software: bool) -> Result<Self> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapters = instance.enumerate_adapters(wgpu::Backends::all()).await;
        let seen: Vec<String> = adapters
            .iter()
            .map(|a| {
                let i = a.get_info();
                format!("{} ({:?}, {:?})", i.name, i.device_type, i.backend)
            })
            .collect();
        let rank = |i: &wgpu::AdapterInfo| match i.device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Other => 3,
            wgpu::DeviceType::Cpu => 4,
        };
        let adapter = adapters
            .into_iter()
            .filter(|a| allow_software || !is_software(&a.get_info()))
            .filter(|a| a.get_downlevel_capabilities().flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS))
            .min_by_key(|a| rank(&a.get_info()));
        let Some(adapter) = adapter else {
            if seen.is_empty() {
                return Err(GpuError::NoAdapter.into());
            }
            return Err(GpuError::SoftwareOnly { seen: seen.join("; ") }.into());
        };
        let info = adapter.get_info();
        let limits = adapter.limits();
        // Device time is measured with timestamp queries where the adapter has them.
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("pantoscope"),
                required_limits: limits.clone(),
                required_features: if timestamps { wgpu::Features::TIMESTAMP_QUERY } else { wgpu::Features::empty() },
                ..Default::default()
            })
            .await
            .map_err(|e| GpuError::DeviceOpen { device: info.name.clone(), message: e.to_string() })?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("integrate.wgsl"),
            source: wgpu::ShaderSource::Wgsl(SHADER_SOURCE.into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("integrate"),
            layout: None,
            module: &module,
            entry_point: Some("integrate"),
            compilation_options: Default::default(),
            cache: None,
        });
        let rail_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("rail.wgsl"),
            source: wgpu::ShaderSource::Wgsl(rail::RAIL_SHADER_SOURCE.into()),
        });
        let rail_pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("rail"),
            layout: None,
            module: &rail_module,
            entry_point: Some("rail"),
            compilation_options: Default::default(),
            cache: None,
        });
        if let Some(e) = scope.pop().await {
            return Err(GpuError::ShaderBuild { device: info.name.clone(), message: e.to_string() }.into());
        }
        let lane_size = std::mem::size_of::<GpuLane>() as u64;
        let var_size = std::mem::size_of::<GpuVar>() as u64;
        let binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let max_lanes = (binding / lane_size.max(var_size)).min(1 << 22) as usize;
        let timestamp_period_ns = if timestamps { Some(queue.get_timestamp_period() as f64) } else { None };
        Ok(GpuBackend {
            device,
            queue,
            pipeline,
            rail_pipeline,
            info,
            limits,
            max_lanes_per_chunk: max_lanes,
            timestamp_period_ns,
        })
    }

    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    fn storage(&self, label: &str, bytes: &[u8]) -> wgpu::Buffer {
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
        })
    }

    /// Map a MAP_READ buffer (after its copy was submitted) and copy its first `count` elements out.
    pub(crate) async fn read_back<T: Pod>(&self, buf: &wgpu::Buffer, count: usize) -> Result<Vec<T>> {
        let slice = buf.slice(0..(count * std::mem::size_of::<T>()) as u64);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| failed("poll", e))?;
        rx.recv().map_err(|_| failed("readback", "callback dropped"))?.map_err(|e| failed("readback", e))?;
        let out = {
            let view = slice.get_mapped_range().map_err(|e| failed("readback mapping", format!("{e:?}")))?;
            bytemuck::cast_slice::<u8, T>(&view).to_vec()
        };
        buf.unmap();
        Ok(out)
    }

    /// Integrate and return the raw lanes (final state and accumulators), for tests and diagnostics.
    pub fn run_lanes(&self, batch: &Batch, cfg: &RunConfig) -> Result<Vec<GpuLane>> {
        Ok(pollster::block_on(self.run_async(batch, cfg))?.0)
    }

    /// Whether this device measures its own time (timestamp queries).
    pub fn has_timestamps(&self) -> bool {
        self.timestamp_period_ns.is_some()
    }

    /// The lanes, and the device's integration time (s) where it takes timestamp queries.
    async fn run_async(&self, batch: &Batch, cfg: &RunConfig) -> Result<(Vec<GpuLane>, Option<f64>)> {
        if batch.is_empty() {
            return Ok((Vec::new(), self.timestamp_period_ns.map(|_| 0.0)));
        }
        // Two timestamps a dispatch, resolved and read back every TIMESTAMP_SLOTS dispatches.
        const TIMESTAMP_SLOTS: u32 = 256;
        let stamps = self.timestamp_period_ns.map(|period| {
            let qs = self.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("integrate timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: 2 * TIMESTAMP_SLOTS,
            });
            let size = (2 * TIMESTAMP_SLOTS * wgpu::QUERY_SIZE) as u64;
            let resolve = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps"),
                size,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let read = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps readback"),
                size,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            (qs, resolve, read, period)
        });
        let mut device_ns = 0.0;
        let sys: Vec<GpuSys> = batch.systems.iter().map(GpuSys::from).collect();
        let sys_bytes = bytemuck::cast_slice(&sys);
        if sys_bytes.len() as u64 > self.limits.max_storage_buffer_binding_size {
            return Err(GpuError::Limits {
                what: format!("{} distinct systems ({} MiB)", sys.len(), sys_bytes.len() >> 20),
                limit: format!("storage binding of {} MiB", self.limits.max_storage_buffer_binding_size >> 20),
            }
            .into());
        }
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let sys_buf = self.storage("systems", sys_bytes);
        let chunk = self.max_lanes_per_chunk.min(batch.len()).max(1);
        let var_buf = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("variants"),
            size: (chunk * std::mem::size_of::<GpuVar>()) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let lane_bytes = (chunk * std::mem::size_of::<GpuLane>()) as u64;
        let lane_buf = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("lanes"),
            size: lane_bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let readback = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: lane_bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let params_buf = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("params"),
            size: std::mem::size_of::<GpuParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = self.pipeline.get_bind_group_layout(0);
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("integrate"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: params_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: sys_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: var_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: lane_buf.as_entire_binding() },
            ],
        });
        if let Some(e) = oom.pop().await {
            return Err(
                GpuError::OutOfMemory { what: format!("a chunk of {chunk} variants"), message: e.to_string() }.into()
            );
        }
        if let Some(e) = scope.pop().await {
            return Err(failed("buffer setup", e).into());
        }

        let mut out = Vec::with_capacity(batch.len());
        for vars in batch.variants.chunks(chunk) {
            let n = vars.len();
            let gv: Vec<GpuVar> = vars.iter().map(GpuVar::from).collect();
            let gl: Vec<GpuLane> = vars.iter().map(|v| initial_lane(v, &batch.systems[v.sys as usize])).collect();
            self.queue.write_buffer(&var_buf, 0, bytemuck::cast_slice(&gv));
            self.queue.write_buffer(&lane_buf, 0, bytemuck::cast_slice(&gl));
            let groups = (n as u32).div_ceil(WORKGROUP);
            let max_x = self.limits.max_compute_workgroups_per_dimension;
            let (gx, gy) = if groups <= max_x { (groups, 1) } else { (max_x, groups.div_ceil(max_x)) };
            let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
            let mut step = 0;
            let mut slot = 0u32;
            while step < cfg.steps {
                let count = STEPS_PER_DISPATCH.min(cfg.steps - step);
                let p = GpuParams {
                    n_lanes: n as u32,
                    pitch: gx * WORKGROUP,
                    step_begin: step,
                    step_count: count,
                    eval_begin: cfg.eval_begin_step,
                    window_steps: cfg.window_steps,
                    skip_windows: cfg.skip_windows,
                    bisect_iters: cfg.bisect_iters,
                    _n_dof: batch.n_dof as u32,
                    dt: cfg.dt as f32,
                    floor: ENVELOPE_FLOOR as f32,
                    _pad: 0,
                };
                self.queue.write_buffer(&params_buf, 0, bytemuck::bytes_of(&p));
                let mut enc =
                    self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("step") });
                {
                    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some("integrate"),
                        timestamp_writes: stamps.as_ref().map(|(qs, ..)| wgpu::ComputePassTimestampWrites {
                            query_set: qs,
                            beginning_of_pass_write_index: Some(2 * slot),
                            end_of_pass_write_index: Some(2 * slot + 1),
                        }),
                    });
                    pass.set_pipeline(&self.pipeline);
                    pass.set_bind_group(0, &bind, &[]);
                    pass.dispatch_workgroups(gx, gy, 1);
                }
                let last = step + count >= cfg.steps;
                if last {
                    enc.copy_buffer_to_buffer(&lane_buf, 0, &readback, 0, (n * std::mem::size_of::<GpuLane>()) as u64);
                }
                slot += 1;
                let flush = stamps.is_some() && (last || slot == TIMESTAMP_SLOTS);
                if let (true, Some((qs, resolve, read, _))) = (flush, &stamps) {
                    enc.resolve_query_set(qs, 0..2 * slot, resolve, 0);
                    enc.copy_buffer_to_buffer(resolve, 0, read, 0, (2 * slot * wgpu::QUERY_SIZE) as u64);
                }
                self.queue.submit([enc.finish()]);
                // Wait per dispatch so the uniform written next cannot race this one's reads
                // and a hung device is noticed here.
                self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| failed("poll", e))?;
                if let (true, Some((_, _, read, period))) = (flush, &stamps) {
                    let t: Vec<u64> = self.read_back(read, 2 * slot as usize).await?;
                    device_ns += t.chunks(2).map(|p| p[1].saturating_sub(p[0]) as f64).sum::<f64>() * period;
                    slot = 0;
                }
                step += count;
            }
            if let Some(e) = scope.pop().await {
                return Err(GpuError::Failed {
                    stage: "integration",
                    on: format!(" on {}", self.info.name),
                    message: e.to_string(),
                }
                .into());
            }
            let lanes: Vec<GpuLane> = self.read_back(&readback, n).await?;
            if let Some((i, l)) = lanes.iter().enumerate().find(|(_, l)| l.status == 0 && l.steps_done != cfg.steps) {
                return Err(GpuError::ShortRun {
                    device: self.info.name.clone(),
                    what: format!("variant {}", out.len() + i),
                    done: l.steps_done as u64,
                    steps: cfg.steps as u64,
                }
                .into());
            }
            out.extend_from_slice(&lanes);
        }
        Ok((out, stamps.map(|_| device_ns * 1e-9)))
    }
}

impl Backend for GpuBackend {
    fn name(&self) -> String {
        format!(
            "gpu ({}, {:?}, {:?}{}, f32)",
            self.info.name,
            self.info.device_type,
            self.info.backend,
            if is_software(&self.info) { ", software" } else { "" }
        )
    }

    fn precision(&self) -> Precision {
        Precision::F32
    }

    fn run(&self, batch: &Batch, cfg: &RunConfig) -> Result<Vec<Accum>> {
        Ok(self.run_lanes(batch, cfg)?.iter().map(accum).collect())
    }

    fn run_timed(&self, batch: &Batch, cfg: &RunConfig) -> Result<(Vec<Accum>, Option<f64>)> {
        let (lanes, device_s) = pollster::block_on(self.run_async(batch, cfg))?;
        Ok((lanes.iter().map(accum).collect(), device_s))
    }

    fn chunk_hint(&self) -> usize {
        self.max_lanes_per_chunk.min(super::GPU_CHUNK)
    }

    fn run_rail(&self, setups: &[crate::rail::kernel::RailSetup]) -> Result<Vec<crate::rail::stats::ContactStats>> {
        self.run_rail_setups(setups)
    }
}
