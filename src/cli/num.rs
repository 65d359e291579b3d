//! Checks of numeric options: every number given on the command line is
//! finite and in a range that makes sense, or the subcommand stops before
//! doing anything, with an error that names the option and what it expects.

use std::time::Duration;

/// Longest `--duration` (and any span of seconds) accepted: a year.
pub const MAX_SECONDS: f64 = 365.0 * 86_400.0;

/// Fastest simulated time accepted (device seconds per host second).
pub const MAX_SPEED: f64 = 1000.0;

/// A number as a person would write it back (1e308, not 309 digits).
pub fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `v` finite and within `lo..=hi`; `what` says what the option is, in words.
pub fn within(name: &str, v: f64, lo: f64, hi: f64, what: &str) -> anyhow::Result<f64> {
    if !(v.is_finite() && (lo..=hi).contains(&v)) {
        anyhow::bail!("{name} {}: expected {what} from {} to {}", show(v), show(lo), show(hi));
    }
    Ok(v)
}

/// `v` finite, above 0 and at most `hi`.
pub fn positive(name: &str, v: f64, hi: f64, what: &str) -> anyhow::Result<f64> {
    if !(v.is_finite() && v > 0.0 && v <= hi) {
        anyhow::bail!("{name} {}: expected {what} above 0 and at most {}", show(v), show(hi));
    }
    Ok(v)
}

/// A positive number of seconds, at most `hi`, as a [`Duration`].
pub fn seconds(name: &str, v: f64, hi: f64) -> anyhow::Result<Duration> {
    positive(name, v, hi, "a number of seconds")?;
    Duration::try_from_secs_f64(v)
        .map_err(|_| anyhow::anyhow!("{name} {}: not a usable number of seconds", show(v)))
}

/// A count within `lo..=hi`.
pub fn count(name: &str, v: usize, lo: usize, hi: usize, what: &str) -> anyhow::Result<usize> {
    if !(lo..=hi).contains(&v) {
        anyhow::bail!("{name} {v}: expected {what} from {lo} to {hi}");
    }
    Ok(v)
}

/// An angle in degrees, -360 to 360.
pub fn angle(name: &str, v: f64) -> anyhow::Result<f64> {
    within(name, v, -360.0, 360.0, "an angle in degrees")
}

/// A model diameter in metres (above 0, at most 10 m).
pub fn diameter(name: &str, v: f64) -> anyhow::Result<f64> {
    positive(name, v, 10.0, "a diameter in metres")
}

/// A probability, 0 to 1.
pub fn probability(name: &str, v: f64) -> anyhow::Result<f64> {
    within(name, v, 0.0, 1.0, "a probability")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absurd_numbers_are_refused_by_name() {
        let e = seconds("--duration", 1e20, MAX_SECONDS).unwrap_err().to_string();
        assert_eq!(e, "--duration 1e20: expected a number of seconds above 0 and at most 31536000");
        assert!(seconds("--duration", f64::NAN, MAX_SECONDS).is_err());
        assert_eq!(seconds("--duration", 1.5, MAX_SECONDS).unwrap(), Duration::from_millis(1500));
        assert!(count("--queue", 0, 4, 1 << 20, "batches").unwrap_err().to_string().contains("--queue 0"));
        assert!(angle("--alpha", -5.0).is_ok() && angle("--alpha", f64::INFINITY).is_err());
        assert!(diameter("--diameter", 1e308).is_err() && probability("drop", 1.5).is_err());
    }
}
