// Pantograph on a rigid conductor rail: the same algorithm as src/rail/kernel.rs, one
// variant per invocation, f32. Read the two side by side; tests/rail_gpu.rs holds them together.
//
// Layout: rail modal state interleaved by variant, st[(slot * n_modes + mode) * n_var + var] =
// (q, q'), slot 0 = x (state), 1 = stage input, 2 = RK4 accumulator. The pantograph state,
// the 20 Hz filter and the statistics live in the variant's Lane.
//
// lavapipe stops an invocation after 65535 loop iterations per dispatch without an error, so
// the host sizes `step_count` from the loop iterations of one step, every lane counts its steps
// and the host rejects a short one. Mode loops run over blocks of 8 (two vec4 chains), as the
// CPU's 8 interleaved accumulators and rotation chains. shared.wgsl (laws and limits) is
// prepended by the host.

struct Params {
    n_var: u32,
    n_modes: u32,
    pitch: u32,
    step_count: u32,
}

struct RailVar {
    a_k: array<f32, RAIL_MAX_PANTO_DOF * RAIL_MAX_PANTO_DOF>,
    a_c: array<f32, RAIL_MAX_PANTO_DOF * RAIL_MAX_PANTO_DOF>,
    m_g: array<f32, RAIL_MAX_PANTO_DOF>,
    m_h: array<f32, RAIL_MAX_PANTO_DOF>,
    g: array<f32, RAIL_MAX_PANTO_DOF>,
    h: array<f32, RAIL_MAX_PANTO_DOF>,
    filt: array<f32, 10>,
    np: u32,
    ns: u32,
    steps: u32,
    win0: u32,
    win1: u32,
    phi_hat: f32,
    k_x: f32,
    speed: f32,
    k_class: f32,
    c_class: f32,
    y_static: f32,
    f_static: f32,
    alpha: f32,
    beta: f32,
    mu_abs: f32,
    str_a: f32,
    inv_vs: f32,
    eps2: f32,
    v_base: f32,
    f_x_static: f32,
    e_v: f32,
    irr_amp: f32,
    irr_k: f32,
    dt: f32,
    span: f32,
    _pad0: f32,
}

struct Lane {
    d: array<f32, RAIL_MAX_PANTO_DOF>,
    dd: array<f32, RAIL_MAX_PANTO_DOF>,
    filt_z: vec4<f32>,
    steps_done: u32,
    non_finite: u32,
    n: u32,
    loss: u32,
    sum: f32,
    sum2: f32,
    min_f: f32,
    max_f: f32,
    fsum: f32,
    fsum2: f32,
    fmin: f32,
    fmax: f32,
    upl_sup: f32,
    upl_con: f32,
    // Kahan compensations of sum, sum2, fsum, fsum2 (kernel::Kahan).
    sum_c: f32,
    sum2_c: f32,
    fsum_c: f32,
    fsum2_c: f32,
    _pad0: f32,
    _pad1: f32,
}

struct KSum {
    s: f32,
    c: f32,
}

fn kahan(s: f32, c: f32, x: f32) -> KSum {
    let y = x - c;
    let t = s + y;
    var r: KSum;
    r.c = (t - s) - y;
    r.s = t;
    return r;
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> vars: array<RailVar>;
@group(0) @binding(2) var<storage, read> tables: array<vec2<f32>>;
@group(0) @binding(3) var<storage, read_write> st: array<vec2<f32>>;
@group(0) @binding(4) var<storage, read_write> lanes: array<Lane>;

// This invocation's constants, loaded once (not copied per stage).
var<private> V: RailVar;
var<private> pat_q: array<f32, RAIL_PATTERN_SLOTS>;
var<private> pat_v: array<f32, RAIL_PATTERN_SLOTS>;
var<private> fsup: array<f32, RAIL_PATTERN_SLOTS>;
// Pantograph: state, stage input, accumulator, and the derivative of the current stage.
var<private> pd: array<f32, RAIL_MAX_PANTO_DOF>;
var<private> pdd: array<f32, RAIL_MAX_PANTO_DOF>;
var<private> td: array<f32, RAIL_MAX_PANTO_DOF>;
var<private> tdd: array<f32, RAIL_MAX_PANTO_DOF>;
var<private> ad: array<f32, RAIL_MAX_PANTO_DOF>;
var<private> add: array<f32, RAIL_MAX_PANTO_DOF>;
var<private> kd: array<f32, RAIL_MAX_PANTO_DOF>;
var<private> kdd: array<f32, RAIL_MAX_PANTO_DOF>;

struct Contact {
    f_c: f32,
    w_c: f32,
    z_p: f32,
}

fn ix(slot: u32, mode: u32, v: u32) -> u32 {
    return (slot * P.n_modes + mode) * P.n_var + v;
}

fn ld(slot: u32, mode: u32, v: u32) -> vec2<f32> {
    if mode < P.n_modes {
        return st[ix(slot, mode, v)];
    }
    return vec2<f32>(0.0);
}

// Class and sign of pattern slot p (mode n = p + 1 mod 2 Ns): beam::pattern_of.
fn pattern(p: u32, ns: u32) -> vec2<f32> {
    let res = (p + 1u) % (2u * ns);
    if res == 0u || res == ns {
        return vec2<f32>(0.0, 0.0);
    }
    if res < ns {
        return vec2<f32>(f32(res), 1.0);
    }
    return vec2<f32>(f32(2u * ns - res), -1.0);
}

// The 8 rotation chains of `trig`: sines and cosines of (l + 1) theta, l = 0..7, and of 8 theta.
struct Chains {
    s_lo: vec4<f32>,
    s_hi: vec4<f32>,
    c_lo: vec4<f32>,
    c_hi: vec4<f32>,
    sw: f32,
    cw: f32,
}

fn chains(th: f32) -> Chains {
    let s1 = sin(th);
    let c1 = cos(th);
    var s: array<f32, 8>;
    var c: array<f32, 8>;
    var a = s1;
    var b = c1;
    // Unrolled (no loop): seven rotations by theta, as the CPU's loop over W.
    s[0] = a; c[0] = b; var an = a * c1 + b * s1; b = b * c1 - a * s1; a = an;
    s[1] = a; c[1] = b; an = a * c1 + b * s1; b = b * c1 - a * s1; a = an;
    s[2] = a; c[2] = b; an = a * c1 + b * s1; b = b * c1 - a * s1; a = an;
    s[3] = a; c[3] = b; an = a * c1 + b * s1; b = b * c1 - a * s1; a = an;
    s[4] = a; c[4] = b; an = a * c1 + b * s1; b = b * c1 - a * s1; a = an;
    s[5] = a; c[5] = b; an = a * c1 + b * s1; b = b * c1 - a * s1; a = an;
    s[6] = a; c[6] = b; an = a * c1 + b * s1; b = b * c1 - a * s1; a = an;
    s[7] = a; c[7] = b; an = a * c1 + b * s1; b = b * c1 - a * s1; a = an;
    var r: Chains;
    r.s_lo = vec4<f32>(s[0], s[1], s[2], s[3]);
    r.s_hi = vec4<f32>(s[4], s[5], s[6], s[7]);
    r.c_lo = vec4<f32>(c[0], c[1], c[2], c[3]);
    r.c_hi = vec4<f32>(c[4], c[5], c[6], c[7]);
    r.sw = a * c1 - b * s1;
    r.cw = b * c1 + a * s1;
    return r;
}

fn advance(ch: ptr<function, Chains>) {
    let sw = (*ch).sw;
    let cw = (*ch).cw;
    let sl = (*ch).s_lo * cw + (*ch).c_lo * sw;
    let sh = (*ch).s_hi * cw + (*ch).c_hi * sw;
    (*ch).c_lo = (*ch).c_lo * cw - (*ch).s_lo * sw;
    (*ch).c_hi = (*ch).c_hi * cw - (*ch).s_hi * sw;
    (*ch).s_lo = sl;
    (*ch).s_hi = sh;
}

fn hsum(a: vec4<f32>, b: vec4<f32>) -> f32 {
    return ((((((((0.0 + a.x) + a.y) + a.z) + a.w) + b.x) + b.y) + b.z) + b.w);
}

// One right-hand side at time t of state slot `src` (rail) and td/tdd (pantograph, the stage
// input), then the RK4 bookkeeping of stage `stage` (1..4): derivatives go into the
// accumulator and the next stage input, or (stage 4) into the state.
fn stage(v: u32, t: f32, src: u32, stage_no: u32) -> Contact {
    let n8 = (P.n_modes + 7u) / 8u;
    let p2 = 2u * V.ns;
    let xc = V.speed * t;
    // Pass A: modal sums and per-residue sums. (k_x V) t, as the CPU's trig().
    var ch = chains(V.k_x * V.speed * t);
    var a0l = vec4<f32>(0.0); var a0h = vec4<f32>(0.0);
    var a1l = vec4<f32>(0.0); var a1h = vec4<f32>(0.0);
    var a2l = vec4<f32>(0.0); var a2h = vec4<f32>(0.0);
    for (var p = 0u; p < p2; p++) {
        pat_q[p] = 0.0;
        pat_v[p] = 0.0;
    }
    for (var b = 0u; b < n8; b++) {
        let m = b * 8u;
        let x0 = ld(src, m, v); let x1 = ld(src, m + 1u, v); let x2 = ld(src, m + 2u, v); let x3 = ld(src, m + 3u, v);
        let x4 = ld(src, m + 4u, v); let x5 = ld(src, m + 5u, v); let x6 = ld(src, m + 6u, v); let x7 = ld(src, m + 7u, v);
        let ql = vec4<f32>(x0.x, x1.x, x2.x, x3.x); let qh = vec4<f32>(x4.x, x5.x, x6.x, x7.x);
        let vl = vec4<f32>(x0.y, x1.y, x2.y, x3.y); let vh = vec4<f32>(x4.y, x5.y, x6.y, x7.y);
        let nl = vec4<f32>(f32(m + 1u), f32(m + 2u), f32(m + 3u), f32(m + 4u));
        let nh = nl + vec4<f32>(4.0);
        a0l += ch.s_lo * ql; a0h += ch.s_hi * qh;
        a1l += ch.s_lo * vl; a1h += ch.s_hi * vh;
        a2l += (ch.c_lo * nl) * ql; a2h += (ch.c_hi * nh) * qh;
        // Modes past n_modes load as zero and add nothing.
        pat_q[m % p2] += x0.x; pat_v[m % p2] += x0.y;
        pat_q[(m + 1u) % p2] += x1.x; pat_v[(m + 1u) % p2] += x1.y;
        pat_q[(m + 2u) % p2] += x2.x; pat_v[(m + 2u) % p2] += x2.y;
        pat_q[(m + 3u) % p2] += x3.x; pat_v[(m + 3u) % p2] += x3.y;
        pat_q[(m + 4u) % p2] += x4.x; pat_v[(m + 4u) % p2] += x4.y;
        pat_q[(m + 5u) % p2] += x5.x; pat_v[(m + 5u) % p2] += x5.y;
        pat_q[(m + 6u) % p2] += x6.x; pat_v[(m + 6u) % p2] += x6.y;
        pat_q[(m + 7u) % p2] += x7.x; pat_v[(m + 7u) % p2] += x7.y;
        advance(&ch);
    }
    let wc = hsum(a0l, a0h) * V.phi_hat;
    let wcd = hsum(a1l, a1h) * V.phi_hat;
    let wx = hsum(a2l, a2h) * V.phi_hat * V.k_x;
    for (var p = 0u; p < p2; p++) {
        let cs = pattern(p, V.ns);
        let k = u32(cs.x);
        fsup[p] = 0.0;
        if k != 0u {
            let qr = pat_q[k - 1u] - pat_q[p2 - k - 1u];
            let vr = pat_v[k - 1u] - pat_v[p2 - k - 1u];
            fsup[p] = cs.y * (V.k_class * qr + V.c_class * vr);
        }
    }
    var zs = 0.0;
    var zc = 0.0;
    if V.irr_amp != 0.0 {
        zs = sin(V.irr_k * xc);
        zc = cos(V.irr_k * xc);
    }
    var gd = 0.0;
    var gdd = 0.0;
    var hdd = 0.0;
    for (var i = 0u; i < V.np; i++) {
        gd += V.g[i] * td[i];
        gdd += V.g[i] * tdd[i];
        hdd += V.h[i] * tdd[i];
    }
    let y = V.y_static + gd - wc - V.irr_amp * zs;
    let yd = gdd - wcd - V.speed * (wx + V.irr_amp * V.irr_k * zc);
    let f_c = contact_force(V.alpha, V.beta, y, yd);
    let vs = V.v_base + hdd;
    // Uniform for the run: no friction work at all where mu = 0.
    var f_x = 0.0;
    if V.mu_abs != 0.0 {
        f_x = -friction_factor(V.mu_abs, vs, V.eps2, V.str_a, V.inv_vs, V.e_v) * f_c;
    }
    let fz = f_c - V.f_static;
    let fx = f_x - V.f_x_static;
    for (var r = 0u; r < V.np; r++) {
        var acc = -fz * V.m_g[r] + fx * V.m_h[r];
        for (var k = 0u; k < V.np; k++) {
            acc = acc - V.a_k[r * RAIL_MAX_PANTO_DOF + k] * td[k] - V.a_c[r * RAIL_MAX_PANTO_DOF + k] * tdd[k];
        }
        kd[r] = tdd[r];
        kdd[r] = acc;
    }

    // Pass B: rail derivatives and the RK4 update, mode by mode (each mode reads only itself).
    let h = V.dt;
    let half = 0.5 * h;
    let sixth = h / 6.0;
    let fphi = f_c * V.phi_hat;
    ch = chains(V.k_x * V.speed * t);
    for (var b = 0u; b < n8; b++) {
        let m0 = b * 8u;
        for (var l = 0u; l < 8u; l++) {
            let m = m0 + l;
            if m >= P.n_modes {
                break;
            }
            var s = 0.0;
            if l < 4u { s = ch.s_lo[l]; } else { s = ch.s_hi[l - 4u]; }
            let i = ix(src, m, v);
            let xs = st[i];
            let tb = tables[m * P.n_var + v];
            let dq = xs.y;
            let dqd = fphi * s - tb.x * xs.x - tb.y * xs.y - fsup[m % p2];
            let dk = vec2<f32>(dq, dqd);
            let x0 = st[ix(0u, m, v)];
            if stage_no == 1u {
                st[ix(2u, m, v)] = dk;
                st[ix(1u, m, v)] = x0 + half * dk;
            } else if stage_no == 2u {
                st[ix(2u, m, v)] += 2.0 * dk;
                st[ix(1u, m, v)] = x0 + half * dk;
            } else if stage_no == 3u {
                st[ix(2u, m, v)] += 2.0 * dk;
                st[ix(1u, m, v)] = x0 + h * dk;
            } else {
                st[ix(0u, m, v)] = x0 + sixth * (st[ix(2u, m, v)] + dk);
            }
        }
        advance(&ch);
    }
    for (var r = 0u; r < V.np; r++) {
        if stage_no == 1u {
            ad[r] = kd[r]; add[r] = kdd[r];
            td[r] = pd[r] + half * kd[r]; tdd[r] = pdd[r] + half * kdd[r];
        } else if stage_no == 2u {
            ad[r] += 2.0 * kd[r]; add[r] += 2.0 * kdd[r];
            td[r] = pd[r] + half * kd[r]; tdd[r] = pdd[r] + half * kdd[r];
        } else if stage_no == 3u {
            ad[r] += 2.0 * kd[r]; add[r] += 2.0 * kdd[r];
            td[r] = pd[r] + h * kd[r]; tdd[r] = pdd[r] + h * kdd[r];
        } else {
            pd[r] = pd[r] + sixth * (ad[r] + kd[r]);
            pdd[r] = pdd[r] + sixth * (add[r] + kdd[r]);
            td[r] = pd[r]; tdd[r] = pdd[r];
        }
    }
    var c: Contact;
    c.f_c = f_c;
    c.w_c = wc;
    c.z_p = gd;
    return c;
}

fn support_displacement(j: u32) -> f32 {
    let th = 3.14159265358979 * f32(j) / f32(V.ns);
    let s1 = sin(th);
    let c1 = cos(th);
    var s = s1;
    var co = c1;
    var w = 0.0;
    for (var r = 1u; r < V.ns; r++) {
        w += s * (pat_q[r - 1u] - pat_q[2u * V.ns - r - 1u]);
        let sn = s * c1 + co * s1;
        co = co * c1 - s * s1;
        s = sn;
    }
    return w * V.phi_hat;
}

fn filter_push(lane: ptr<function, Lane>, x_in: f32) -> f32 {
    var x = x_in;
    var z = (*lane).filt_z;
    // Section 1 (z.x, z.y), section 2 (z.z, z.w): transposed direct form II, as Filter::push.
    var y = V.filt[0] * x + z.x;
    z.x = V.filt[1] * x - V.filt[3] * y + z.y;
    z.y = V.filt[2] * x - V.filt[4] * y;
    x = y;
    y = V.filt[5] * x + z.z;
    z.z = V.filt[6] * x - V.filt[8] * y + z.w;
    z.w = V.filt[7] * x - V.filt[9] * y;
    (*lane).filt_z = z;
    return y;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn rail(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = gid.x + gid.y * P.pitch;
    if v >= P.n_var {
        return;
    }
    var lane = lanes[v];
    V = vars[v];
    if lane.non_finite != 0u || lane.steps_done > V.steps {
        return;
    }
    for (var r = 0u; r < RAIL_MAX_PANTO_DOF; r++) {
        pd[r] = lane.d[r];
        pdd[r] = lane.dd[r];
        td[r] = pd[r];
        tdd[r] = pdd[r];
    }
    for (var s = 0u; s < P.step_count; s++) {
        let k = lane.steps_done;
        if k > V.steps {
            break;
        }
        let t = f32(k) * V.dt;
        let h = V.dt;
        let ct = stage(v, t, 0u, 1u);
        // Comparisons are false for NaN.
        let fc_ok = abs(ct.f_c) <= RAIL_DIVERGED_FORCE_N;
        let w_ok = abs(ct.w_c) <= RAIL_DIVERGED_DISPLACEMENT_M && abs(ct.z_p) <= RAIL_DIVERGED_DISPLACEMENT_M;
        if !(fc_ok && w_ok) {
            lane.non_finite = 1u;
            break;
        }
        let fdev = ct.f_c - V.f_static;
        let ff = filter_push(&lane, fdev);
        if k >= V.win0 && k <= V.win1 {
            lane.n += 1u;
            var k1 = kahan(lane.sum, lane.sum_c, fdev);
            lane.sum = k1.s; lane.sum_c = k1.c;
            k1 = kahan(lane.sum2, lane.sum2_c, fdev * fdev);
            lane.sum2 = k1.s; lane.sum2_c = k1.c;
            lane.min_f = min(lane.min_f, ct.f_c);
            lane.max_f = max(lane.max_f, ct.f_c);
            k1 = kahan(lane.fsum, lane.fsum_c, ff);
            lane.fsum = k1.s; lane.fsum_c = k1.c;
            k1 = kahan(lane.fsum2, lane.fsum2_c, ff * ff);
            lane.fsum2 = k1.s; lane.fsum2_c = k1.c;
            lane.fmin = min(lane.fmin, ff + V.f_static);
            lane.fmax = max(lane.fmax, ff + V.f_static);
            if ct.f_c <= 0.0 {
                lane.loss += 1u;
            }
            lane.upl_con = max(lane.upl_con, ct.w_c);
            let j = u32(floor(V.speed * t / V.span + 0.5));
            if j >= 1u && j < V.ns {
                lane.upl_sup = max(lane.upl_sup, support_displacement(j));
            }
        }
        lane.steps_done = k + 1u;
        if k == V.steps {
            break;
        }
        let th = t + 0.5 * h;
        let t1 = f32(k + 1u) * V.dt;
        _ = stage(v, th, 1u, 2u);
        _ = stage(v, th, 1u, 3u);
        _ = stage(v, t1, 1u, 4u);
    }
    for (var r = 0u; r < RAIL_MAX_PANTO_DOF; r++) {
        lane.d[r] = pd[r];
        lane.dd[r] = pdd[r];
    }
    lanes[v] = lane;
}
