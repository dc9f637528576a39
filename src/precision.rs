//! Floating-point precision of a run: the [`Real`] trait every integrator is generic over, the
//! [`Precision`] a user picks, and [`with_real!`](crate::with_real) to turn the one into the other.
//!
//! It sits at the root because the pantograph kernel (`sim`), the rail kernel (`rail`) and the
//! backends all need it, and none of them may depend on another for it.

use num_traits::Float;
use serde::Serialize;

/// The arithmetic the friction law is written in (`model::laws::friction_factor` and its parts):
/// what a run's [`Real`] and the nested dual numbers of `bifurcation::normal_form` both
/// provide, so that the Lyapunov coefficients differentiate the very law the integrators call.
/// The method names differ from `Float`'s so that code generic over [`Real`] stays unambiguous.
pub trait LawScalar:
    Copy
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
{
    /// An f64 constant (rounded to nearest in f32).
    fn lit(x: f64) -> Self;
    fn law_sqrt(self) -> Self;
    fn law_exp(self) -> Self;
    fn law_abs(self) -> Self;
}

macro_rules! law_scalar_float {
    ($t:ty) => {
        impl LawScalar for $t {
            #[inline(always)]
            fn lit(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn law_sqrt(self) -> Self {
                self.sqrt()
            }
            #[inline(always)]
            fn law_exp(self) -> Self {
                self.exp()
            }
            #[inline(always)]
            fn law_abs(self) -> Self {
                self.abs()
            }
        }
    };
}
law_scalar_float!(f32);
law_scalar_float!(f64);

/// Floating-point type of a run (f32 or f64).
pub trait Real: Float + LawScalar + Default + Send + Sync + std::fmt::Debug + 'static {
    /// Convert an f64 constant or parameter (rounded to nearest in f32).
    fn c(x: f64) -> Self;
    fn f64(self) -> f64;
}

impl Real for f32 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self as f64
    }
}

impl Real for f64 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self
    }
}

/// The precision a run computes in. The GPU computes in f32 only (WGSL has no portable f64).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F32,
    F64,
}

impl Precision {
    pub fn label(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

/// Evaluate an expression generic over [`Real`] at a run-time [`Precision`]: inside `$body`,
/// `$t` names `f32` or `f64`.
///
/// ```
/// use pantoscope::precision::{Precision, Real};
/// let bits = pantoscope::with_real!(Precision::F32, T => std::mem::size_of::<T>() * 8);
/// assert_eq!(bits, 32);
/// ```
#[macro_export]
macro_rules! with_real {
    ($p:expr, $t:ident => $body:expr) => {
        match $p {
            $crate::precision::Precision::F32 => {
                type $t = f32;
                $body
            }
            $crate::precision::Precision::F64 => {
                type $t = f64;
                $body
            }
        }
    };
}
