//! The bifurcation structure behind a linear stability boundary: what kind of Hopf point the
//! sliding state loses stability through, from the smooth field's normal form.
//!
//! - `normal_form`: first and second Lyapunov coefficients of any smooth field at a Hopf point
//!   (Kuznetsov's formulas, exact derivatives from nested dual numbers);
//! - `sliding`: the pantograph's sliding-in-contact field as such a smooth field, and where an
//!   oscillation leaves it (contact loss, one-sided contact damping);
//! - `hopf`: the Hopf points of a model's boundary, their kind and the band of mu in which the
//!   smooth normal form describes the cycle, and Bautin points along a boundary curve.

pub mod hopf;
pub mod normal_form;
pub mod sliding;

pub use hopf::{bautin_between, hopf_on_side, hopf_point, BautinPoint, HopfError, HopfKind, HopfPoint};
pub use normal_form::{hopf_normal_form, HopfNormalForm, NormalFormError, SmoothField};
pub use sliding::SlidingField;
