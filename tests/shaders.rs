//! Every WGSL shader passes naga validation, and the Rust structs shared with the GPU match the
//! shader's layouts member by member (sizes and offsets from naga's layouter).

use std::mem::{offset_of, size_of};

use naga::valid::{Capabilities, ValidationFlags, Validator};
use pantoscope::backend::gpu::{GpuLane, GpuParams, GpuSys, GpuVar, SHADERS, SHARED_CONSTANTS, WORKGROUP};

/// A shader as the host compiles it (kernels with shared.wgsl prepended).
fn module(file: &str) -> naga::Module {
    let (_, src) = SHADERS.iter().find(|(f, _)| *f == file).unwrap_or_else(|| panic!("{file} is not in SHADERS"));
    naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{file}: {}", e.emit_to_string(src)))
}

#[test]
fn every_shader_validates() {
    // Every .wgsl file in shaders/ is one the host compiles, and validates as compiled.
    let mut files: Vec<String> = std::fs::read_dir("shaders")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "wgsl"))
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut listed: Vec<String> = SHADERS.iter().map(|(f, _)| f.to_string()).collect();
    listed.sort();
    assert_eq!(files, listed, "shaders/ and backend::gpu::SHADERS must list the same files");
    for (file, _) in SHADERS {
        let m = module(file);
        Validator::new(ValidationFlags::all(), Capabilities::empty())
            .validate(&m)
            .unwrap_or_else(|e| panic!("{file}: {e:?}"));
    }
}

/// The value of a scalar constant's initialiser.
fn literal(m: &naga::Module, c: &naga::Constant) -> f64 {
    match m.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::U32(v)) => v as f64,
        naga::Expression::Literal(naga::Literal::I32(v)) => v as f64,
        naga::Expression::Literal(naga::Literal::F32(v)) => v as f64,
        ref e => panic!("constant {:?} is not a plain literal: {e:?}", c.name),
    }
}

#[test]
fn shared_constants_match_their_rust_definitions() {
    let m = module("shared.wgsl");
    let mut wgsl: Vec<(String, f64)> =
        m.constants.iter().map(|(_, c)| (c.name.clone().expect("named constant"), literal(&m, c))).collect();
    wgsl.sort_by(|a, b| a.0.cmp(&b.0));
    // Rust values as the shader stores them (f32).
    let mut rust: Vec<(String, f64)> =
        SHARED_CONSTANTS.iter().map(|(n, v)| (n.to_string(), *v as f32 as f64)).collect();
    rust.sort_by(|a, b| a.0.cmp(&b.0));
    assert_eq!(wgsl, rust, "shaders/shared.wgsl vs backend::gpu::SHARED_CONSTANTS");
    // No kernel redefines a limit of its own: the kernels add no constants to the shared ones.
    for file in ["integrate.wgsl", "rail.wgsl"] {
        let k = module(file);
        let names: Vec<String> = k.constants.iter().filter_map(|(_, c)| c.name.clone()).collect();
        let extra: Vec<&String> = names.iter().filter(|n| !wgsl.iter().any(|(w, _)| w == *n)).collect();
        assert!(extra.is_empty(), "{file} defines constants outside shared.wgsl: {extra:?}");
    }
}

#[test]
fn workgroup_sizes_come_from_the_shared_constant() {
    for file in ["integrate.wgsl", "rail.wgsl"] {
        let m = module(file);
        assert_eq!(m.entry_points.len(), 1, "{file}: one entry point");
        assert_eq!(
            m.entry_points[0].workgroup_size,
            [WORKGROUP, 1, 1],
            "{file}: workgroup size vs backend::gpu::WORKGROUP"
        );
    }
}

/// (size, [(member name, offset)]) of a struct in the module.
fn layout(m: &naga::Module, name: &str) -> (u32, Vec<(String, u32)>) {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(m.to_ctx()).unwrap();
    for (h, ty) in m.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let _ = layouter[h];
                return (*span, members.iter().map(|mb| (mb.name.clone().unwrap_or_default(), mb.offset)).collect());
            }
        }
    }
    panic!("struct {name} not in the shader");
}

macro_rules! check_struct {
    ($m:expr, $wgsl:literal, $rust:ty, [$($field:ident),* $(,)?]) => {{
        let (size, members) = layout(&$m, $wgsl);
        assert_eq!(size as usize, size_of::<$rust>(), "size of {} vs {}", $wgsl, stringify!($rust));
        let rust: Vec<(String, u32)> = vec![$((stringify!($field).to_string(), offset_of!($rust, $field) as u32)),*];
        assert_eq!(members, rust, "members of {} vs {}", $wgsl, stringify!($rust));
    }};
}

#[test]
fn batch_structs_match_the_shader() {
    let m = module("integrate.wgsl");
    check_struct!(
        m,
        "Params",
        GpuParams,
        [
            n_lanes,
            pitch,
            step_begin,
            step_count,
            eval_begin,
            window_steps,
            skip_windows,
            bisect_iters,
            _n_dof,
            dt,
            floor,
            _pad
        ]
    );
    check_struct!(m, "Sys", GpuSys, [ak, ac, mg, mh, g, h, jxk, jxc, jzk, jzc, jx_mg, jx_mh, jz_mg, jz_mh]);
    check_struct!(
        m,
        "Var",
        GpuVar,
        [
            sys, alpha, beta, f_cs, s0, v_base, mu_abs, eps2, str_a, inv_vs, e_v, wire_amp, wire_w, y_static,
            dip_depth, dip_t0, dip_w, _pad0, _pad1, _pad2, probe
        ]
    );
    check_struct!(
        m,
        "Lane",
        GpuLane,
        [
            q,
            qd,
            mode,
            status,
            events,
            samples,
            armed,
            cross0,
            cross1,
            first_loss,
            win_max,
            win_pos,
            win_neg,
            prev_win_max,
            prev_pos,
            prev_neg,
            reg0,
            reg1,
            reg2,
            reg3,
            reg4,
            first_win_max,
            loss_time,
            peak_fc,
            max_gap,
            sum_fx,
            sum_fz,
            d_prev,
            t_first0,
            t_first1,
            t_last0,
            t_last1,
            steps_done,
            t_zero
        ]
    );
}

#[test]
fn rail_structs_match_the_shader() {
    use pantoscope::backend::gpu::rail::{RailLaneGpu, RailParams, RailVarGpu};
    let m = module("rail.wgsl");
    check_struct!(m, "Params", RailParams, [n_var, n_modes, pitch, step_count]);
    check_struct!(
        m,
        "RailVar",
        RailVarGpu,
        [
            a_k, a_c, m_g, m_h, g, h, filt, np, ns, steps, win0, win1, phi_hat, k_x, speed, k_class, c_class, y_static,
            f_static, alpha, beta, mu_abs, str_a, inv_vs, eps2, v_base, f_x_static, e_v, irr_amp, irr_k, dt, span,
            _pad0
        ]
    );
    check_struct!(
        m,
        "Lane",
        RailLaneGpu,
        [
            d, dd, filt_z, steps_done, non_finite, n, loss, sum, sum2, min_f, max_f, fsum, fsum2, fmin, fmax, upl_sup,
            upl_con, sum_c, sum2_c, fsum_c, fsum2_c, _pad0, _pad1
        ]
    );
}
