//! Long calls that Ctrl-C stops: the work runs on a scoped thread with the GIL released while the
//! calling thread looks for signals; a signal's exception (`KeyboardInterrupt`) sets the flag the
//! engine polls every few thousand steps, and is raised once the work has stopped (within a few
//! milliseconds of the signal, far inside half a second).

use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How often the calling thread looks for signals while the work runs.
const POLL: Duration = Duration::from_millis(20);

/// Runs `work(interrupt)` with the GIL released, stopping it when a signal handler raises.
pub fn interruptible<T: Send>(py: Python<'_>, work: impl FnOnce(&AtomicBool) -> T + Send) -> PyResult<T> {
    let flag = AtomicBool::new(false);
    let mut raised: Option<PyErr> = None;
    let out = py.detach(|| {
        std::thread::scope(|scope| {
            let caller = std::thread::current();
            let flag = &flag;
            let handle = scope.spawn(move || {
                let out = work(flag);
                caller.unpark();
                out
            });
            while !handle.is_finished() {
                std::thread::park_timeout(POLL);
                if raised.is_none() && !handle.is_finished() {
                    if let Err(error) = Python::attach(|py| py.check_signals()) {
                        raised = Some(error);
                        flag.store(true, Ordering::Relaxed);
                    }
                }
            }
            handle.join().expect("the engine's work does not panic")
        })
    });
    match raised {
        Some(error) => Err(error),
        None => Ok(out),
    }
}
