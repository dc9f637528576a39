//! Vertical lumped-mass pantographs: the single-mass and two-mass (double-mass) models.
//!
//! These have no horizontal DOF, so `H = 0`: friction does no work on them and cannot
//! destabilise them. That is the physics, not an omission: it is why the seed needs the
//! articulated frame to explain knuckle-backward flutter (its Fig. 19 / Ref. 30 discussion).

use nalgebra::{DMatrix, DVector};

use super::{contact_and_friction, Params, Spring, System};

fn dashpot(n: usize, c: f64, b: &DVector<f64>) -> DMatrix<f64> {
    debug_assert_eq!(b.len(), n);
    c * b * b.transpose()
}

/// Head m1 (in contact) on k1/c1 over frame m2 on k2/c2 to the roof (thesis Eq. 5.9).
pub(crate) fn assemble_two_mass(p: &Params) -> System {
    let head_to_frame = DVector::from_row_slice(&[1.0, -1.0]);
    let frame_to_roof = DVector::from_row_slice(&[0.0, 1.0]);
    let springs = vec![
        Spring { name: "k_head", k: p.get("k_head_n_per_m"), b: head_to_frame.clone() },
        Spring { name: "k_frame", k: p.get("k_frame_n_per_m"), b: frame_to_roof.clone() },
    ];
    let damping =
        dashpot(2, p.get("c_head_n_s_per_m"), &head_to_frame) + dashpot(2, p.get("c_frame_n_s_per_m"), &frame_to_roof);
    let (contact, friction, wire) = contact_and_friction(p);
    System {
        dof_names: vec!["z_head", "z_frame"],
        dof_units: vec!["m", "m"],
        mass: DMatrix::from_diagonal(&DVector::from_row_slice(&[p.get("m_head_kg"), p.get("m_frame_kg")])),
        stiffness: System::stiffness_of(2, &springs),
        springs,
        damping,
        g: DVector::from_row_slice(&[1.0, 0.0]),
        h: DVector::zeros(2),
        joint_x: DVector::zeros(2),
        joint_z: DVector::from_row_slice(&[-p.get("m_head_kg"), 0.0]),
        pitch: DVector::zeros(2),
        contact_offset_m: 0.0,
        // A vertical model: the head mass is the pan-head, joint and all; no horizontal motion.
        head_cg: [DVector::zeros(2), DVector::from_row_slice(&[1.0, 0.0])],
        joint_point: [DVector::zeros(2), DVector::from_row_slice(&[1.0, 0.0])],
        contact,
        friction,
        wire,
    }
}

pub(crate) fn assemble_single_mass(p: &Params) -> System {
    let b = DVector::from_row_slice(&[1.0]);
    let springs = vec![Spring { name: "k", k: p.get("k_n_per_m"), b: b.clone() }];
    let (contact, friction, wire) = contact_and_friction(p);
    System {
        dof_names: vec!["z"],
        dof_units: vec!["m"],
        mass: DMatrix::from_element(1, 1, p.get("m_kg")),
        stiffness: System::stiffness_of(1, &springs),
        springs,
        damping: dashpot(1, p.get("c_n_s_per_m"), &b),
        joint_z: -p.get("m_kg") * &b,
        g: b.clone(),
        h: DVector::zeros(1),
        joint_x: DVector::zeros(1),
        pitch: DVector::zeros(1),
        contact_offset_m: 0.0,
        head_cg: [DVector::zeros(1), b.clone()],
        joint_point: [DVector::zeros(1), b.clone()],
        contact,
        friction,
        wire,
    }
}
