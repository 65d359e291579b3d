//! `wtdaq demo` on a busy machine, through the real binary: with a process
//! spinning on one core of the machine, a short demo still records every
//! sample (the virtual rig waits for the recorder over TCP, its streams wait
//! for each other, and each run ends by the samples' clock, not the host's),
//! every planned set-point yields a point, the summary says so, and the
//! campaign folder is named for the campaign (`DIR/demo`), the report beside
//! it in `DIR/report`.

use std::process::{Command, Stdio};

/// A process spinning on one core until dropped (killed by its id).
struct Busy(std::process::Child);

impl Busy {
    fn start() -> Busy {
        Busy(Command::new("sh").args(["-c", "while :; do :; done"]).stdin(Stdio::null()).spawn().unwrap())
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

// Before the rig paced itself to its slowest stream this failed on a loaded
// machine: the debug build's load-cell server, always behind, kept the rig's
// thread to itself and starved the tunnel's, whose reader then timed out,
// reconnected and lost samples, or whose run reached the demo's time limit.
#[test]
fn a_short_demo_on_a_busy_machine_loses_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let busy = Busy::start();
    let o =
        crate::support::cli::run(&["demo", "--out", out.to_str().unwrap(), "--setpoints", "2", "--quiet"]);
    drop(busy);
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let summary = stdout.lines().find(|l| l.starts_with("demo: ")).unwrap_or_else(|| panic!("{stdout}"));
    assert!(summary.contains("nothing lost"), "{summary}");
    assert!(summary.contains("16 of 16 planned set-points taken"), "{summary}");
    for line in stdout.lines().filter(|l| l.starts_with("recorded ")) {
        assert!(line.contains("(0 lost, 0 overrun, 0 CRC errors)"), "{line}");
        assert!(line.contains("(0 lost, 0 overrun, 0 bad lines)"), "{line}");
        assert!(line.ends_with("stopped: the rig's schedule ended"), "{line}");
    }
    // The campaign is named for what it is; the report stays where CI looks for it.
    assert!(out.join("demo").join("sphere-a0").join("run.toml").is_file());
    assert!(!out.join("runs").exists());
    assert!(out.join("report").join("report.html").is_file());
}
