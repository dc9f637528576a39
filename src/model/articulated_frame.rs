//! The 7-DOF articulated-frame pantograph (`shared/design/reference-model.md`).
//!
//! Plane ZX, X along travel in knuckle-forward running, Z up, origin at the main shaft O. The
//! lower arm O-K and upper arm K-J are rigid uniform bars. The linkage coordinate `u` moves the
//! joint J along the four-bar path (kappa u, u) and strains nothing; the elastic coordinate `w`
//! moves J by (w, 0) against the lumped frame stiffness k_w. That split is what the classic
//! double-mass model lacks: the frame's horizontal elastic mode near 11 Hz, which couples with
//! the vertical linkage mode under knuckle-backward friction.

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};

use super::{contact_and_friction, ModelError, Params, Spring, System};

pub(crate) const DOF_NAMES: [&str; 7] = ["x_s", "z_s", "u", "w", "theta", "z_p", "q_b"];
const DOF_UNITS: [&str; 7] = ["m", "m", "m", "m", "rad", "m", "m"];
const N: usize = 7;

/// Half-sine bending shape of the strips: mean of psi and of psi^2.
const PSI_MEAN: f64 = 2.0 / std::f64::consts::PI;
const PSI2_MEAN: f64 = 0.5;

/// R(r) = (-r_z, r_x): velocity of point r under a unit rotation about the origin (theta turns X to Z).
fn rot(r: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-r.y, r.x)
}

/// Arm-rotation gains: (d phi1, d phi2) per unit joint displacement `target` of J.
fn arm_gains(k: Vector2<f64>, j: Vector2<f64>, target: Vector2<f64>) -> Result<Vector2<f64>, ModelError> {
    let a = Matrix2::from_columns(&[rot(k), rot(j - k)]);
    a.lu().solve(&target).ok_or_else(|| {
        ModelError::Geometry(format!(
            "knuckle ({}, {}) m and joint ({}, {}) m are collinear with the main shaft: the linkage cannot move the joint",
            k.x, k.y, j.x, j.y
        ))
    })
}

/// Adds `m Jt^T Jt` for a body whose translation Jacobian rows are `jx`, `jz`.
fn add_translation(m: &mut DMatrix<f64>, mass: f64, jx: &DVector<f64>, jz: &DVector<f64>) {
    *m += mass * (jx * jx.transpose() + jz * jz.transpose());
}

pub(crate) fn assemble(p: &Params) -> Result<System, ModelError> {
    let k = Vector2::new(p.get("knuckle_x_m"), p.get("knuckle_z_m"));
    let j = Vector2::new(p.get("joint_x_m"), p.get("joint_z_m"));
    let kappa = p.get("kappa");
    let l = p.get("l_m");
    let hh = p.get("hh_m");
    let a = p.get("a_mm") * 1e-3;

    let g_u = arm_gains(k, j, Vector2::new(kappa, 1.0))?;
    let g_w = arm_gains(k, j, Vector2::new(1.0, 0.0))?;

    let e = |i: usize| DVector::from_fn(N, |r, _| if r == i { 1.0 } else { 0.0 });
    let row = |vals: [f64; N]| DVector::from_row_slice(&vals);
    // Arm rotations as rows over q.
    let phi1 = row([0.0, 0.0, g_u.x, g_w.x, 0.0, 0.0, 0.0]);
    let phi2 = row([0.0, 0.0, g_u.y, g_w.y, 0.0, 0.0, 0.0]);
    let shaft_x = e(0);
    let shaft_z = e(1);
    // Translation of a frame point: the shaft's plus the arms' rotations.
    let frame_point = |terms: &[(&DVector<f64>, Vector2<f64>)]| {
        let mut jx = shaft_x.clone();
        let mut jz = shaft_z.clone();
        for (phi, r) in terms {
            let v = rot(*r);
            jx += v.x * *phi;
            jz += v.y * *phi;
        }
        (jx, jz)
    };

    let mut mass = DMatrix::zeros(N, N);
    // Main shaft.
    add_translation(&mut mass, p.get("m0_kg"), &shaft_x, &shaft_z);
    // Lower arm O-K: CG at K/2, inertia m L^2 / 12 about it.
    let m1 = p.get("m1_kg");
    let (jx, jz) = frame_point(&[(&phi1, k / 2.0)]);
    add_translation(&mut mass, m1, &jx, &jz);
    mass += m1 * k.norm_squared() / 12.0 * &phi1 * phi1.transpose();
    // Upper arm K-J: CG at (K+J)/2.
    let m2 = p.get("m2_kg");
    let (jx, jz) = frame_point(&[(&phi1, k), (&phi2, (j - k) / 2.0)]);
    add_translation(&mut mass, m2, &jx, &jz);
    mass += m2 * (j - k).norm_squared() / 12.0 * &phi2 * phi2.transpose();
    // Pan-head body, CG hh above J: (x_J - hh theta, z_J).
    let head_x = row([1.0, 0.0, kappa, 1.0, -hh, 0.0, 0.0]);
    let head_z = row([0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let mh = p.get("mh_kg");
    add_translation(&mut mass, mh, &head_x, &head_z);
    mass += p.get("ih_kg_m2") * e(4) * e(4).transpose();
    // Strips: rigid with the head in X and pitch, own vertical DOFs (z_p, q_b) with a consistent block.
    let h = row([1.0, 0.0, kappa, 1.0, -l, 0.0, 0.0]);
    let mp = p.get("mp_kg");
    mass += mp * &h * h.transpose();
    mass += p.get("ip_kg_m2") * e(4) * e(4).transpose();
    mass[(5, 5)] += mp;
    mass[(5, 6)] += mp * PSI_MEAN;
    mass[(6, 5)] += mp * PSI_MEAN;
    mass[(6, 6)] += mp * PSI2_MEAN;

    let ks = p.get("ks_n_per_m");
    let springs = vec![
        Spring { name: "k_s (shaft X)", k: ks, b: e(0) },
        Spring { name: "k_s (shaft Z)", k: ks, b: e(1) },
        Spring { name: "k_u (uplift mechanism)", k: p.get("ku_n_per_m"), b: e(2) },
        Spring { name: "k_w (frame)", k: p.get("kw_n_per_m"), b: e(3) },
        Spring { name: "k_theta (pitch)", k: p.get("kth_n_m_per_rad"), b: e(4) },
        Spring { name: "k_h (head suspension)", k: p.get("kh_n_per_m"), b: e(5) - e(1) - e(2) },
        Spring { name: "gamma k_b (strip bending)", k: p.get("gamma") * p.get("kb_n_per_m"), b: e(6) },
    ];
    let stiffness = System::stiffness_of(N, &springs);
    let g = row([0.0, 0.0, 0.0, 0.0, a, 1.0, 1.0]);
    // Pan-head section = head body + strips: its inertia forces, seen by the joint transducers.
    let joint_x = -(mh * &head_x + mp * &h);
    let joint_z = -(mh * &head_z + mp * (e(5) + PSI_MEAN * e(6)));
    let (contact, friction, wire) = contact_and_friction(p);

    let keep =
        [p.effect("shaft_compliant"), p.effect("shaft_compliant"), true, p.effect("frame_elastic"), true, true, true];
    let mut sys = System {
        dof_names: DOF_NAMES.to_vec(),
        dof_units: DOF_UNITS.to_vec(),
        mass,
        springs,
        stiffness,
        damping: DMatrix::zeros(N, N),
        g,
        h,
        joint_x,
        joint_z,
        pitch: e(4),
        contact_offset_m: a,
        head_cg: [head_x.clone(), head_z.clone()],
        joint_point: [row([1.0, 0.0, kappa, 1.0, 0.0, 0.0, 0.0]), head_z.clone()],
        contact,
        friction,
        wire,
    }
    .reduce(&keep);
    // Rayleigh damping on the reduced structure, so removed DOFs leave no trace in C_s.
    sys.damping = p.get("rayleigh_a0_per_s") * &sys.mass + p.get("rayleigh_a1_s") * &sys.stiffness;
    Ok(sys)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arm_gains_match_reference() {
        let k = Vector2::new(1.30, 0.90);
        let j = Vector2::new(0.10, 2.00);
        let gu = arm_gains(k, j, Vector2::new(-0.1, 1.0)).unwrap();
        let gw = arm_gains(k, j, Vector2::new(1.0, 0.0)).unwrap();
        assert!((gu.x - 0.486).abs() < 1e-3 && (gu.y + 0.307).abs() < 1e-3, "g_u = {gu:?}");
        assert!((gw.x + 0.478).abs() < 1e-3 && (gw.y + 0.518).abs() < 1e-3, "g_w = {gw:?}");
    }

    #[test]
    fn collinear_geometry_is_an_error() {
        let k = Vector2::new(1.0, 1.0);
        let j = Vector2::new(2.0, 2.0);
        let err = arm_gains(k, j, Vector2::new(1.0, 0.0)).unwrap_err();
        assert!(err.to_string().contains("collinear"), "{err}");
    }
}
