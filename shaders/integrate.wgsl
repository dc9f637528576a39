// Nonlinear pantograph integration, one variant per invocation, f32.
//
// The state is the deviation from the static sliding state, and contact and friction forces
// enter as deviations from their static values (f_cs, S0 f_cs), as on the CPU: f32 then rounds
// the motion relative to its own size.
//
// The same algorithm as src/sim/kernel.rs (read the two side by side): event-located RK4 with
// contact switches bisected, contact force alpha y + beta max(y', 0) while y > 0, regularised
// Coulomb (optionally Stribeck) friction, and the same on-the-fly accumulators. Struct layouts
// match src/backend/gpu.rs (checked by naga in tests/shaders.rs).
//
// Vectors of the 8 (padded) DOFs are vec4 pairs and 8x8 matrices four mat4x4 blocks, so the
// linear algebra has no loops: the state stays in registers on real GPUs, and llvmpipe's limit
// of 65535 loop iterations per invocation and dispatch is spent on steps alone. `steps_done`
// lets the host check that every step of every dispatch really ran.

// shared.wgsl (laws and limits) is prepended by the host.

struct Params {
    n_lanes: u32,
    pitch: u32,            // lanes per row of the 2-D dispatch grid
    step_begin: u32,
    step_count: u32,
    eval_begin: u32,
    window_steps: u32,
    skip_windows: u32,
    bisect_iters: u32,
    _n_dof: u32,
    dt: f32,
    floor: f32,
    _pad: u32,
}

// A padded 8-vector.
struct V8 {
    lo: vec4<f32>,
    hi: vec4<f32>,
}

// A padded 8x8 matrix as blocks [[b00, b01], [b10, b11]].
struct M8 {
    b00: mat4x4<f32>,
    b01: mat4x4<f32>,
    b10: mat4x4<f32>,
    b11: mat4x4<f32>,
}

struct Sys {
    ak: M8,
    ac: M8,
    mg: V8,
    mh: V8,
    g: V8,
    h: V8,
    jxk: V8,
    jxc: V8,
    jzk: V8,
    jzc: V8,
    jx_mg: f32,
    jx_mh: f32,
    jz_mg: f32,
    jz_mh: f32,
}

struct Var {
    sys: u32,
    alpha: f32,
    beta: f32,
    f_cs: f32,    // static contact force alpha y_s
    s0: f32,      // static friction factor mu_k(V) sgn(v_base)
    v_base: f32,
    mu_abs: f32,
    eps2: f32,
    str_a: f32,
    inv_vs: f32,
    e_v: f32,
    wire_amp: f32,
    wire_w: f32,
    y_static: f32,
    dip_depth: f32,
    dip_t0: f32,
    dip_w: f32,
    _pad0: f32,
    _pad1: f32,
    _pad2: f32,
    probe: V8,
}

struct Lane {
    q: V8,
    qd: V8,
    mode: u32,
    status: u32,
    events: u32,
    samples: u32,
    armed: u32,
    cross0: u32,
    cross1: u32,
    first_loss: f32,
    win_max: f32,
    win_pos: f32,
    win_neg: f32,
    prev_win_max: f32,
    prev_pos: f32,
    prev_neg: f32,
    reg0: f32,
    reg1: f32,
    reg2: f32,
    reg3: f32,
    reg4: f32,
    first_win_max: f32,
    loss_time: f32,
    peak_fc: f32,
    max_gap: f32,
    sum_fx: f32,
    sum_fz: f32,
    d_prev: f32,
    t_first0: f32,
    t_first1: f32,
    t_last0: f32,
    t_last1: f32,
    steps_done: u32,
    t_zero: f32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> systems: array<Sys>;
@group(0) @binding(2) var<storage, read> vars: array<Var>;
@group(0) @binding(3) var<storage, read_write> lanes: array<Lane>;

struct St {
    q: V8,
    qd: V8,
}

fn dot8(a: V8, b: V8) -> f32 {
    return dot(a.lo, b.lo) + dot(a.hi, b.hi);
}

fn mv(m: M8, x: V8) -> V8 {
    return V8(m.b00 * x.lo + m.b01 * x.hi, m.b10 * x.lo + m.b11 * x.hi);
}

fn add8(a: V8, b: V8) -> V8 {
    return V8(a.lo + b.lo, a.hi + b.hi);
}

fn scale8(a: V8, s: f32) -> V8 {
    return V8(a.lo * s, a.hi * s);
}

struct Fo {
    y: f32,
    yd: f32,
    fc: f32,
    fx: f32,
    dfc: f32,
    dfx: f32,
}

fn forces(si: u32, vi: u32, t: f32, x: St, on: f32) -> Fo {
    let v = vars[vi];
    let g = systems[si].g;
    var dev = dot8(g, x.q);
    var yd = dot8(g, x.qd);
    let hv = v.v_base + dot8(systems[si].h, x.qd);
    if (v.wire_amp != 0.0) {
        let z = wire_profile(v.wire_amp, v.wire_w, v.wire_w * t);
        dev = dev - z.x;
        yd = yd - z.y;
    }
    if (v.dip_depth != 0.0) {
        let z = wire_dip(v.dip_depth, v.dip_w, t - v.dip_t0);
        dev = dev - z.x;
        yd = yd - z.y;
    }
    let y = v.y_static + dev;
    let dfc = contact_force_deviation(on, v.alpha, v.beta, dev, yd, v.f_cs);
    let fc = v.f_cs + dfc;
    let sf = friction_factor(v.mu_abs, hv, v.eps2, v.str_a, v.inv_vs, v.e_v);
    let fx = -sf * fc;
    let dfx = -(sf * dfc + (sf - v.s0) * v.f_cs);
    return Fo(y, yd, fc, fx, dfc, dfx);
}

fn rhs(si: u32, vi: u32, t: f32, x: St, on: f32) -> St {
    let f = forces(si, vi, t, x, on);
    let load = add8(scale8(systems[si].mg, -f.dfc), scale8(systems[si].mh, f.dfx));
    let kq = mv(systems[si].ak, x.q);
    let cv = mv(systems[si].ac, x.qd);
    let qdd = V8(load.lo - kq.lo - cv.lo, load.hi - kq.hi - cv.hi);
    return St(x.qd, qdd);
}

fn axpy(x: St, h: f32, d: St) -> St {
    return St(add8(x.q, scale8(d.q, h)), add8(x.qd, scale8(d.qd, h)));
}

fn rk4(si: u32, vi: u32, t: f32, h: f32, x: St, mode: u32) -> St {
    let on = select(0.0, 1.0, mode == CONTACT);
    let half = 0.5 * h;
    let k1 = rhs(si, vi, t, x, on);
    let k2 = rhs(si, vi, t + half, axpy(x, half, k1), on);
    let k3 = rhs(si, vi, t + half, axpy(x, half, k2), on);
    let k4 = rhs(si, vi, t + h, axpy(x, h, k3), on);
    let sixth = h / 6.0;
    let dq = add8(add8(k1.q, scale8(add8(k2.q, k3.q), 2.0)), k4.q);
    let dqd = add8(add8(k1.qd, scale8(add8(k2.qd, k3.qd), 2.0)), k4.qd);
    return St(add8(x.q, scale8(dq, sixth)), add8(x.qd, scale8(dqd, sixth)));
}

// Root in [0, 1] of the cubic Hermite interpolant of the penetration over a step of length h
// from a to b, whose ends are in opposite contact states: a guess for the switch.
fn hermite_root(si: u32, vi: u32, t: f32, h: f32, a: St, b: St) -> f32 {
    let fa = forces(si, vi, t, a, 0.0);
    let fb = forces(si, vi, t + h, b, 0.0);
    let y0 = fa.y;
    let m0 = fa.yd * h;
    let y1 = fb.y;
    let m1 = fb.yd * h;
    let positive_at_lo = y0 > 0.0;
    var lo = 0.0;
    var hi = 1.0;
    for (var i = 0u; i < HERMITE_HALVINGS; i++) {
        let u = 0.5 * (lo + hi);
        let u2 = u * u;
        let u3 = u2 * u;
        let p = (2.0 * u3 - 3.0 * u2 + 1.0) * y0 + (u3 - 2.0 * u2 + u) * m0 + (3.0 * u2 - 2.0 * u3) * y1 + (u3 - u2) * m1;
        if ((p > 0.0) == positive_at_lo) {
            lo = u;
        } else {
            hi = u;
        }
    }
    return 0.5 * (lo + hi);
}

fn mode_of(si: u32, vi: u32, t: f32, x: St) -> u32 {
    let f = forces(si, vi, t, x, 0.0);
    return select(SEPARATED, CONTACT, f.y > 0.0);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn integrate(@builtin(global_invocation_id) gid: vec3<u32>) {
    let lane = gid.x + gid.y * P.pitch;
    if (lane >= P.n_lanes) {
        return;
    }
    var a = lanes[lane];
    if (a.status != 0u) {
        return;
    }
    let vi = lane;
    let si = vars[vi].sys;
    let dt = P.dt;
    let win_len = f32(P.window_steps) * dt;
    var x = St(a.q, a.qd);
    var mode = a.mode;
    for (var k = P.step_begin; k < P.step_begin + P.step_count; k++) {
        let t = f32(k) * dt;
        let t1 = f32(k + 1u) * dt;
        let in_eval = k >= P.eval_begin;
        let prev = x;
        let trial = rk4(si, vi, t, dt, x, mode);
        if (mode_of(si, vi, t1, trial) == mode) {
            x = trial;
            if (mode == SEPARATED && in_eval) {
                a.loss_time = a.loss_time + dt;
            }
        } else {
            // Locate the contact switches inside this step (the CPU's step_events).
            x = prev;
            // Time inside the step is an offset from t (f32 absolute times are too coarse for
            // dt / 4096), as on the CPU.
            var off = 0.0;
            var separated = 0.0;
            var done = false;
            for (var e = 0u; e < MAX_EVENTS_PER_STEP; e++) {
                let h = dt - off;
                let tt = t + off;
                let tr = rk4(si, vi, tt, h, x, mode);
                if (mode_of(si, vi, tt + h, tr) == mode) {
                    if (mode == SEPARATED) {
                        separated = separated + h;
                    }
                    x = tr;
                    done = true;
                    break;
                }
                // Bracket the switch (Hermite guess, two RK4 checks), then halve it down to
                // h / 2^bisect_iters, exactly as the CPU's step_events.
                var lo = 0.0;
                var hi = h;
                var x_hi = tr;
                let guess = hermite_root(si, vi, tt, h, x, tr);
                let delta = SWITCH_PROBE_OFFSET;
                let probe_hi = min((guess + delta) * h, h);
                if (probe_hi < h) {
                    let xm = rk4(si, vi, tt, probe_hi, x, mode);
                    if (mode_of(si, vi, tt + probe_hi, xm) != mode) {
                        hi = probe_hi;
                        x_hi = xm;
                    } else {
                        lo = probe_hi;
                    }
                }
                let probe_lo = max((guess - delta) * h, 0.0);
                if (probe_lo > lo && probe_lo < hi) {
                    let xm = rk4(si, vi, tt, probe_lo, x, mode);
                    if (mode_of(si, vi, tt + probe_lo, xm) == mode) {
                        lo = probe_lo;
                    } else {
                        hi = probe_lo;
                        x_hi = xm;
                    }
                }
                let resolution = h / exp2(f32(P.bisect_iters));
                // Bounded like the CPU loop: at most bisect_iters halvings are ever needed.
                for (var b = 0u; b < P.bisect_iters && hi - lo > resolution; b++) {
                    let mid = 0.5 * (lo + hi);
                    let xm = rk4(si, vi, tt, mid, x, mode);
                    if (mode_of(si, vi, tt + mid, xm) == mode) {
                        lo = mid;
                    } else {
                        hi = mid;
                        x_hi = xm;
                    }
                }
                if (mode == SEPARATED) {
                    separated = separated + hi;
                }
                off = off + hi;
                x = x_hi;
                mode = mode_of(si, vi, t + off, x);
                a.events = a.events + 1u;
                if (mode == SEPARATED && a.first_loss < 0.0) {
                    a.first_loss = t + off;
                }
            }
            if (!done) {
                let h = dt - off;
                x = rk4(si, vi, t + off, h, x, mode);
                if (mode == SEPARATED) {
                    separated = separated + h;
                }
                mode = mode_of(si, vi, t + dt, x);
            }
            if (in_eval) {
                a.loss_time = a.loss_time + separated;
            }
        }

        // Step-end quantities in the contact state the lane is now in.
        let f = forces(si, vi, t1, x, select(0.0, 1.0, mode == CONTACT));
        let fxj = f.fx - f.dfc * systems[si].jx_mg + f.dfx * systems[si].jx_mh
            - dot8(systems[si].jxk, x.q) - dot8(systems[si].jxc, x.qd);
        let fzj = -f.fc - f.dfc * systems[si].jz_mg + f.dfx * systems[si].jz_mh
            - dot8(systems[si].jzk, x.q) - dot8(systems[si].jzc, x.qd);
        let sig = dot8(vars[vi].probe, x.qd);
        let window_end = ((k + 1u) % P.window_steps) == 0u;
        let w = k / P.window_steps;
        let y = f.y;
        let yd = f.yd;
        // NaN fails every comparison, so a non-finite state is caught by the negated test.
        if (!(abs(y) <= BLOWUP_PENETRATION_M && abs(yd) <= BLOWUP_PENETRATION_RATE_M_PER_S)) {
            a.status = 1u;
            break;
        }
        let d = sig;
        a.win_max = max(a.win_max, abs(d));
        a.win_pos = max(a.win_pos, d);
        a.win_neg = max(a.win_neg, -d);
        if (in_eval) {
            a.peak_fc = max(a.peak_fc, f.fc);
            a.max_gap = max(a.max_gap, -y);
            a.sum_fx = a.sum_fx + fxj;
            a.sum_fz = a.sum_fz + fzj;
            a.samples = a.samples + 1u;
        }
        let fitted = a.reg0 > 0.0;
        let alive = w >= P.skip_windows && (!fitted || a.prev_win_max >= P.floor * a.first_win_max);
        // Zero crossings are evenly spaced even while the amplitude changes; the hysteresis
        // only decides which of them count.
        if (a.d_prev < 0.0 && d >= 0.0) {
            a.t_zero = t + dt * (-a.d_prev) / (d - a.d_prev);
        }
        if (alive) {
            let lo = 0.25 * a.prev_neg;
            let hi = 0.25 * a.prev_pos;
            if (d < -lo) {
                a.armed = 1u;
            }
            if (a.armed != 0u && d >= hi) {
                let tc = a.t_zero;
                if (in_eval) {
                    if (a.cross0 == 0u) {
                        a.t_first0 = tc;
                    }
                    a.t_last0 = tc;
                    a.cross0 = a.cross0 + 1u;
                }
                if (a.cross1 == 0u) {
                    a.t_first1 = tc;
                }
                a.t_last1 = tc;
                a.cross1 = a.cross1 + 1u;
                a.armed = 0u;
            }
        }
        a.d_prev = d;
        if (window_end) {
            let wm = a.win_max;
            let above_floor = !fitted || wm >= P.floor * a.first_win_max;
            if (w >= P.skip_windows && a.first_loss < 0.0 && wm > 0.0 && above_floor) {
                let tc = (f32(w) + 0.5) * win_len;
                let ly = log(wm);
                if (!fitted) {
                    a.first_win_max = wm;
                }
                a.reg0 = a.reg0 + 1.0;
                a.reg1 = a.reg1 + tc;
                a.reg2 = a.reg2 + tc * tc;
                a.reg3 = a.reg3 + ly;
                a.reg4 = a.reg4 + tc * ly;
            }
            a.prev_win_max = wm;
            a.prev_pos = a.win_pos;
            a.prev_neg = a.win_neg;
            a.win_max = 0.0;
            a.win_pos = 0.0;
            a.win_neg = 0.0;
        }
        a.steps_done = a.steps_done + 1u;
    }
    a.q = x.q;
    a.qd = x.qd;
    a.mode = mode;
    lanes[lane] = a;
}
