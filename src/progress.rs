//! Progress of long computations, told to whoever runs them: a program passes its own
//! [`Progress`] (or [`Silent`]); the command line draws bars and stage lines from the same calls.
//!
//! A computation is a sequence of stages; a stage has a number of units (cells, candidate
//! fits, trials, time steps) that may finish on any thread, in any order.

/// Told as a long computation goes. Implementations must be cheap: `advance` may be called
/// once per finished cell from every worker thread.
pub trait Progress: Send + Sync {
    /// A stage begins: its name (`fitting candidate effects`) and its units (0 where unknown).
    fn begin(&self, stage: &str, units: u64);
    /// `n` more units of the current stage are done.
    fn advance(&self, n: u64);
    /// The current stage is over.
    fn end(&self);
}

/// Tells nobody.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {
    fn begin(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64) {}
    fn end(&self) {}
}

/// Run `f` as one stage of `units` units on `p`, ending the stage however `f` returns.
pub fn stage<T>(p: &dyn Progress, name: &str, units: u64, f: impl FnOnce() -> T) -> T {
    struct End<'a>(&'a dyn Progress);
    impl Drop for End<'_> {
        fn drop(&mut self) {
            self.0.end();
        }
    }
    p.begin(name, units);
    let _end = End(p);
    f()
}
