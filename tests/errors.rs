//! Errors are typed: each failure is a variant carrying the offending values, and the binary's
//! exit code follows from the variant (input errors 2, internal and device failures 1).

use pantoscope::diagnose::{effects, DiagnoseError};
use pantoscope::error::{exit_code, InputError, EXIT_FAILURE, EXIT_INPUT};
use pantoscope::linear::LinearError;
use pantoscope::model::{preset, ParamError};

#[test]
fn parameter_errors_carry_key_value_and_expectation() {
    let m = preset::load("frame-flutter").unwrap();
    match m.with("alpha_n_per_m", -1.0) {
        Err(ParamError::OutOfRange { key, value, expected }) => {
            assert_eq!((key, value), ("alpha_n_per_m", -1.0));
            assert_eq!(expected, "a finite number > 0 (N/m)");
        }
        other => panic!("expected OutOfRange, got {other:?}"),
    }
    match m.with("spam", 1.0) {
        Err(ParamError::Unknown { key, expected }) => {
            assert_eq!(key, "spam");
            assert!(expected.contains("ks_n_per_m"), "{expected}");
        }
        other => panic!("expected Unknown, got {other:?}"),
    }
    let rail = pantoscope::rail::load("rail-thesis-1dof").unwrap();
    assert!(matches!(rail.with("run_in_spans", 11.0), Err(ParamError::Inconsistent { .. })));
}

#[test]
fn diagnosis_errors_are_typed() {
    assert!(matches!(effects::parse_arg("stribeck"), Err(DiagnoseError::Effect(_))));
    assert!(matches!(effects::parse_arg("nonsense=1"), Err(DiagnoseError::Effect(_))));
    let dm = preset::load("double-mass").unwrap();
    let offset = effects::find("contact_offset").unwrap();
    assert!(matches!(effects::apply(&dm, offset, 10.0), Err(DiagnoseError::Effect(_))));
}

#[test]
fn gpu_refusals_are_typed() {
    use pantoscope::backend::{gpu::GpuError, select, BackendChoice, Precision};
    let e = select(BackendChoice::Gpu, Precision::F64, true).err().expect("f64 on the GPU is refused");
    assert!(matches!(e.downcast_ref::<GpuError>(), Some(GpuError::F64Unsupported)), "{e}");
    assert_eq!(exit_code(&e), EXIT_INPUT, "an option combination the backend cannot run is an input to fix");
    let none = anyhow::Error::from(GpuError::NoAdapter);
    assert_eq!(exit_code(&none), EXIT_FAILURE, "a machine without an adapter is not an input error");
}

#[test]
fn exit_codes_follow_the_variant() {
    let input = |e: anyhow::Error| exit_code(&e);
    assert_eq!(input(InputError("--count 0".into()).into()), EXIT_INPUT);
    assert_eq!(input(preset::load("nonexistent").unwrap_err().into()), EXIT_INPUT);
    let m = preset::load("frame-flutter").unwrap();
    assert_eq!(input(m.with("mu", f64::NAN).unwrap_err().into()), EXIT_INPUT);
    assert_eq!(input(LinearError::NoContact { force_n: -1.0, mu: 0.0 }.into()), EXIT_INPUT);
    assert_eq!(input(LinearError::Eigen("no convergence".into()).into()), EXIT_FAILURE);
    assert_eq!(input(anyhow::anyhow!("internal: the extended preset does not load back")), EXIT_FAILURE);
    // A context on top does not hide the cause.
    let wrapped = anyhow::Error::from(InputError("bad".into())).context("while reading the spec");
    assert_eq!(exit_code(&wrapped), EXIT_INPUT);
    assert_eq!(input(pantoscope::sim::check_run(0.0, 1e-4).unwrap_err().into()), EXIT_INPUT);
}
