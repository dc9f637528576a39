// Shared by integrate.wgsl and rail.wgsl: the host prepends this file to each (src/backend/gpu.rs,
// src/backend/gpu/rail.rs). It is the WGSL twin of src/model/laws.rs, function for function,
// and names every limit the kernels share with the Rust side once; tests/shaders.rs checks each
// constant here against its Rust definition (backend::gpu::SHARED_CONSTANTS).

// Contact states (sim::kernel::SEPARATED, CONTACT).
const SEPARATED: u32 = 0u;
const CONTACT: u32 = 1u;
// Most contact switches located inside one step (sim::kernel::MAX_EVENTS_PER_STEP).
const MAX_EVENTS_PER_STEP: u32 = 4u;
// Invocations per workgroup of every kernel (backend::gpu::WORKGROUP).
const WORKGROUP_SIZE: u32 = 64u;
// A pantograph lane beyond these has left any physical range (sim::limits).
const BLOWUP_PENETRATION_M: f32 = 1.0;
const BLOWUP_PENETRATION_RATE_M_PER_S: f32 = 1000.0;
// Switch location: halvings of the cubic-Hermite root search, and the offset (in steps) of
// the two RK4 checks around its guess (sim::limits).
const HERMITE_HALVINGS: u32 = 24u;
const SWITCH_PROBE_OFFSET: f32 = 0.00390625;
// A rail run beyond these has diverged (rail::kernel::DIVERGED_FORCE_N, DIVERGED_DISPLACEMENT_M).
const RAIL_DIVERGED_FORCE_N: f32 = 1e9;
const RAIL_DIVERGED_DISPLACEMENT_M: f32 = 1.0;
// Support-pattern slots of the rail kernel: two per span (2 * rail::MAX_SPANS).
const RAIL_PATTERN_SLOTS: u32 = 128u;
// Pantograph DOFs of the rail kernel (rail::kernel::MAX_PANTO_DOF).
const RAIL_MAX_PANTO_DOF: u32 = 8u;
// One full turn (rad): the end of a wire dip's phase (laws::wire_dip).
const TAU: f32 = 6.283185307179586;

// Penalty contact force of penetration y and its rate yd: zero when separated (laws::contact_force).
fn contact_force(alpha: f32, beta: f32, y: f32, yd: f32) -> f32 {
    if y > 0.0 {
        return alpha * y + beta * max(yd, 0.0);
    }
    return 0.0;
}

// The same law as a deviation from the static force f_cs, in a known contact state
// (on = 1 in contact, 0 separated), dev = y - y_s (laws::contact_force_deviation).
fn contact_force_deviation(on: f32, alpha: f32, beta: f32, dev: f32, yd: f32, f_cs: f32) -> f32 {
    return on * (alpha * dev + beta * max(yd, 0.0)) + (on - 1.0) * f_cs;
}

// |mu| v / sqrt(v^2 + eps^2) (laws::coulomb_factor).
fn coulomb_factor(mu_abs: f32, v: f32, eps2: f32) -> f32 {
    return mu_abs * v / sqrt(v * v + eps2);
}

// 1 + A (exp(-|v|/v_s) - exp(-V/v_s)), exactly 1 for A = 0 (laws::stribeck_factor).
fn stribeck_factor(a: f32, v_abs: f32, inv_vs: f32, e_v: f32) -> f32 {
    return 1.0 + a * (exp(-v_abs * inv_vs) - e_v);
}

// S(v) = mu_k(|v|) sgn_eps(v); friction force -S f_c (laws::friction_factor).
fn friction_factor(mu_abs: f32, v: f32, eps2: f32, a: f32, inv_vs: f32, e_v: f32) -> f32 {
    let s = coulomb_factor(mu_abs, v, eps2);
    if a != 0.0 {
        return s * stribeck_factor(a, abs(v), inv_vs, e_v);
    }
    return s;
}

// A wire dip of depth d, duration 2 pi / w, tau after its start: height and rate (laws::wire_dip).
fn wire_dip(depth: f32, w: f32, tau: f32) -> vec2<f32> {
    let phase = w * tau;
    let half = 0.5 * depth;
    if (phase >= 0.0 && phase <= TAU) {
        return vec2<f32>(-half * (1.0 - cos(phase)), -half * w * sin(phase));
    }
    return vec2<f32>(0.0, 0.0);
}

// Height A sin(phase) of a sinusoidal wire profile and its rate A w cos(phase) (laws::wire_profile).
fn wire_profile(amp: f32, w: f32, phase: f32) -> vec2<f32> {
    return vec2<f32>(amp * sin(phase), amp * w * cos(phase));
}
