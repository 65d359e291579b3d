//! Progress of long offline work, told by the library and drawn by the CLI.
//!
//! Reducing a campaign, exporting it to Parquet, drawing a report's figures
//! and recording the demo's runs take seconds to minutes, and a user at the
//! tunnel wants to see them move. The library does not draw anything: it
//! reports *tasks* ("reducing", 578 MB; "drawing", 23 figures) to a
//! [`Progress`] it was given, and the command line (`cli/progress.rs`) turns
//! them into terminal progress bars. Tests, scripts and `--quiet` pass
//! [`Progress::none`], which costs a branch per call.
//!
//! A task's positions are plain counts in the task's [`Unit`]; the library
//! calls [`Task::inc`] from any thread (the reduction's workers report bytes
//! as they read them), so tasks are `Send + Sync`.

use std::fmt;
use std::sync::Arc;

/// What a task counts, so that the drawer can print it the right way.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Bytes of input read (shown as MB and MB/s).
    Bytes,
    /// Figures drawn.
    Figures,
    /// Seconds of device time recorded.
    Seconds,
}

/// Something that draws tasks: implemented by the command line.
pub trait Drawer: Send + Sync {
    /// Start a task called `label` that will count up to `total` `unit`s.
    fn task(&self, label: &str, total: u64, unit: Unit) -> Box<dyn TaskDrawer>;
}

/// One task being drawn: implemented by the command line.
pub trait TaskDrawer: Send + Sync {
    /// The task is at `pos` of its total.
    fn set_position(&self, pos: u64);
    /// The task has done `n` more.
    fn inc(&self, n: u64);
    /// The task is over (the drawer may clear it or leave it on screen).
    fn finish(&self);
}

/// Where a library function tells its progress: nowhere ([`Progress::none`],
/// the default) or a [`Drawer`] of the caller's.
#[derive(Clone, Default)]
pub struct Progress(Option<Arc<dyn Drawer>>);

impl Progress {
    /// Tell nobody.
    pub fn none() -> Self {
        Self(None)
    }

    /// Tell `drawer`.
    pub fn to(drawer: impl Drawer + 'static) -> Self {
        Self(Some(Arc::new(drawer)))
    }

    /// Whether anyone is told (a caller may skip work done only for the bar,
    /// such as summing the sizes of the input files).
    pub fn is_shown(&self) -> bool {
        self.0.is_some()
    }

    /// Start a task; see [`Drawer::task`].
    pub fn task(&self, label: &str, total: u64, unit: Unit) -> Task {
        Task(self.0.as_ref().map(|d| d.task(label, total, unit)))
    }
}

impl fmt::Debug for Progress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(if self.0.is_some() { "Progress(shown)" } else { "Progress(none)" })
    }
}

/// A started task; every call is a no-op when nobody is told.
pub struct Task(Option<Box<dyn TaskDrawer>>);

impl Task {
    /// The task is at `pos` of its total.
    pub fn set_position(&self, pos: u64) {
        if let Some(t) = &self.0 {
            t.set_position(pos);
        }
    }

    /// The task has done `n` more.
    pub fn inc(&self, n: u64) {
        if let Some(t) = &self.0 {
            t.inc(n);
        }
    }

    /// The task is over.
    pub fn finish(&self) {
        if let Some(t) = &self.0 {
            t.finish();
        }
    }
}

impl fmt::Debug for Task {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(if self.0.is_some() { "Task(shown)" } else { "Task(none)" })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[derive(Default)]
    struct Log(Arc<Mutex<Vec<String>>>);
    struct LogTask(Arc<Mutex<Vec<String>>>);

    impl Drawer for Log {
        fn task(&self, label: &str, total: u64, unit: Unit) -> Box<dyn TaskDrawer> {
            self.0.lock().unwrap().push(format!("start {label} {total} {unit:?}"));
            Box::new(LogTask(self.0.clone()))
        }
    }
    impl TaskDrawer for LogTask {
        fn set_position(&self, pos: u64) {
            self.0.lock().unwrap().push(format!("at {pos}"));
        }
        fn inc(&self, n: u64) {
            self.0.lock().unwrap().push(format!("inc {n}"));
        }
        fn finish(&self) {
            self.0.lock().unwrap().push("finish".into());
        }
    }

    #[test]
    fn none_tells_nobody_and_a_drawer_hears_every_call() {
        let t = Progress::none().task("x", 3, Unit::Bytes);
        t.inc(1);
        t.finish();
        assert!(!Progress::none().is_shown());

        let log = Log::default();
        let seen = log.0.clone();
        let p = Progress::to(log);
        assert!(p.is_shown());
        let t = p.task("reducing", 10, Unit::Bytes);
        t.inc(4);
        t.set_position(9);
        t.finish();
        assert_eq!(*seen.lock().unwrap(), ["start reducing 10 Bytes", "inc 4", "at 9", "finish"]);
    }
}
