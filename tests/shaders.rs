//! Every WGSL shader passes naga validation, and the Rust structs shared with the GPU match the
//! shader's layouts member by member (sizes and offsets from naga's layouter).

use std::mem::{offset_of, size_of};

use naga::valid::{Capabilities, ValidationFlags, Validator};
use pantoscope::backend::gpu::{GpuLane, GpuParams, GpuSys, GpuVar};

fn module(path: &str) -> naga::Module {
    let src = std::fs::read_to_string(path).unwrap();
    naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{path}: {}", e.emit_to_string(&src)))
}

#[test]
fn every_shader_validates() {
    let mut n = 0;
    for entry in std::fs::read_dir("shaders").unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "wgsl") {
            let m = module(path.to_str().unwrap());
            Validator::new(ValidationFlags::all(), Capabilities::empty())
                .validate(&m)
                .unwrap_or_else(|e| panic!("{}: {e:?}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 1, "no shaders found");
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
    let m = module("shaders/integrate.wgsl");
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
            sys, alpha, beta, f_cs, s0, v_base, mu_abs, eps2, str_a, inv_vs, e_v, wire_amp, wire_w, y_static, _pad0,
            _pad1, probe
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
    let m = module("shaders/rail.wgsl");
    check_struct!(m, "Params", RailParams, [n_var, n_modes, pitch, step_count]);
    check_struct!(
        m,
        "RailVar",
        RailVarGpu,
        [
            a_k,
            a_c,
            m_g,
            m_h,
            g,
            h,
            filt,
            np,
            ns,
            steps,
            win0,
            win1,
            phi_hat,
            k_x,
            speed,
            k_class,
            c_class,
            y_static,
            f_static,
            alpha,
            beta,
            mu_abs,
            str_a,
            str_v,
            v_eps,
            v_base,
            f_x_static,
            mu_k_offset,
            irr_amp,
            irr_k,
            dt,
            span,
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
