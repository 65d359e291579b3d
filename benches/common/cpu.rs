//! CPU seconds from `getrusage`, shared by the benches (each includes this
//! file with `#[path]`): how much work a measurement was, whatever else the
//! machine was doing.

/// User + system CPU seconds of this process (`self_`) or of its waited-for children.
pub fn cpu_s(self_: bool) -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let who = if self_ { libc::RUSAGE_SELF } else { libc::RUSAGE_CHILDREN };
    if unsafe { libc::getrusage(who, &mut ru) } != 0 {
        return f64::NAN;
    }
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(ru.ru_utime) + tv(ru.ru_stime)
}
