//! The validation room: how pantoscope's diagnosis is judged, kept apart from the diagnosis
//! itself. It owns the hidden-effect scenarios, the strengths they hide ([`strengths`]), the
//! rules that call a trial right ([`trials`]) and the confusion matrices of
//! `pantoscope diagnose-bench`. `crate::diagnose` knows nothing of it: a change to a trial
//! rule or a scenario changes what the tests accept here, in this room, never the product's
//! verdicts; a change to the product's rules is judged by the frozen held-out matrix
//! (`docs/held-out.md`, `scripts/held-out.sh`) before and after.

pub mod strengths;
pub mod trials;
