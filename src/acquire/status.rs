//! Counters and the once-a-second console status line.
//!
//! Every stream keeps [`StreamStats`] (atomics, so the status line can read
//! them without stopping anything): samples recorded, lost in gaps,
//! duplicates, bad lines, CRC errors, malformed records, reconnects, samples
//! dropped because the recorder's queue was full (overrun), and samples with
//! a non-zero status word. Nothing is dropped without being counted here and
//! logged in `events.csv`.

use std::sync::atomic::{AtomicU64, Ordering};

/// Counters of one stream.
#[derive(Debug, Default)]
pub struct StreamStats {
    /// Samples handed to the recorder.
    pub samples: AtomicU64,
    /// Samples lost in sequence gaps.
    pub lost: AtomicU64,
    /// Duplicate (or too-late) records dropped.
    pub duplicates: AtomicU64,
    /// Text lines dropped (parse or checksum).
    pub bad_lines: AtomicU64,
    /// Frames dropped for a bad CRC.
    pub crc_errors: AtomicU64,
    /// Malformed datagrams or frame headers.
    pub bad_records: AtomicU64,
    /// Reconnections after a loss.
    pub reconnects: AtomicU64,
    /// Samples dropped because the recorder queue was full.
    pub overrun: AtomicU64,
    /// Samples whose status word was not 0.
    pub status_nonzero: AtomicU64,
    /// Saturation episodes.
    pub saturations: AtomicU64,
}

/// A plain copy of [`StreamStats`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct StatsSnapshot {
    /// Samples handed to the recorder.
    pub samples: u64,
    /// Samples lost in sequence gaps.
    pub lost: u64,
    /// Duplicates dropped.
    pub duplicates: u64,
    /// Bad text lines.
    pub bad_lines: u64,
    /// CRC errors.
    pub crc_errors: u64,
    /// Malformed records.
    pub bad_records: u64,
    /// Reconnections.
    pub reconnects: u64,
    /// Overrun drops.
    pub overrun: u64,
    /// Non-zero status samples.
    pub status_nonzero: u64,
    /// Saturation episodes.
    pub saturations: u64,
}

impl StreamStats {
    /// Add `n` to a counter.
    pub fn add(c: &AtomicU64, n: u64) {
        c.fetch_add(n, Ordering::Relaxed);
    }

    /// A copy of the counters.
    pub fn snapshot(&self) -> StatsSnapshot {
        let g = |c: &AtomicU64| c.load(Ordering::Relaxed);
        StatsSnapshot {
            samples: g(&self.samples),
            lost: g(&self.lost),
            duplicates: g(&self.duplicates),
            bad_lines: g(&self.bad_lines),
            crc_errors: g(&self.crc_errors),
            bad_records: g(&self.bad_records),
            reconnects: g(&self.reconnects),
            overrun: g(&self.overrun),
            status_nonzero: g(&self.status_nonzero),
            saturations: g(&self.saturations),
        }
    }
}

/// What the status line shows besides the counters.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Latest {
    /// Last load-cell F/T, N and N·m.
    pub ft: [f64; 6],
    /// Last q, Pa.
    pub q_pa: f64,
    /// Last speed, m/s.
    pub v_ms: f64,
    /// Last static temperature, K.
    pub t_k: f64,
    /// Load cell, tunnel: no sample for a second (shown DISCONNECTED, values withheld).
    pub stale: [bool; 2],
}

/// One line: time, rates, losses, q and forces, queue use.
pub(super) fn status_line(
    t_s: f64,
    rates: [f64; 2],
    lc: &StatsSnapshot,
    tun: &StatsSnapshot,
    latest: &Latest,
    queue: (usize, usize),
) -> String {
    let losses = |s: &StatsSnapshot| {
        let mut v = vec![format!("lost {}", s.lost)];
        for (n, k) in [
            (s.duplicates, "dup"),
            (s.bad_lines, "bad"),
            (s.crc_errors, "crc"),
            (s.bad_records, "malformed"),
            (s.overrun, "overrun"),
            (s.reconnects, "reconnects"),
        ] {
            if n > 0 {
                v.push(format!("{k} {n}"));
            }
        }
        v.join(" ")
    };
    let f = latest.ft;
    let tunnel = if latest.stale[1] {
        "q, T, v: TUNNEL DISCONNECTED".to_owned()
    } else {
        format!(
            "q {:7.1} Pa {:6.2} psf T {:5.1} C v {:5.1} m/s",
            latest.q_pa,
            crate::units::pa_to_psf(latest.q_pa),
            crate::units::k_to_degc(latest.t_k),
            latest.v_ms
        )
    };
    let loads = if latest.stale[0] {
        "F: LOAD CELL DISCONNECTED".to_owned()
    } else {
        format!("F {:+8.3} {:+8.3} {:+8.3} N", f[0], f[1], f[2])
    };
    format!(
        "[{t_s:7.1} s] loadcell {:6.0} S/s ({}) | tunnel {:5.0} S/s ({}) | {tunnel} | {loads} | queue {}/{}",
        rates[0],
        losses(lc),
        rates[1],
        losses(tun),
        queue.0,
        queue.1
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_shows_losses_only_when_there_are_some() {
        let mut lc = StatsSnapshot { lost: 3, ..Default::default() };
        let tun = StatsSnapshot { bad_lines: 2, ..Default::default() };
        let l = status_line(
            1.0,
            [10_000.0, 1000.0],
            &lc,
            &tun,
            &Latest { q_pa: 95.8, ..Default::default() },
            (1, 64),
        );
        assert!(
            l.contains("10000 S/s (lost 3)") && l.contains("(lost 0 bad 2)") && l.contains("q    95.8 Pa"),
            "{l}"
        );
        lc.crc_errors = 1;
        assert!(status_line(1.0, [0.0; 2], &lc, &tun, &Latest::default(), (0, 1)).contains("crc 1"));
    }

    #[test]
    fn the_line_shows_psf_and_temperature_and_a_disconnected_stream() {
        let s = StatsSnapshot::default();
        let latest = Latest { q_pa: 478.80259, t_k: 293.15, v_ms: 28.0, ..Default::default() };
        let l = status_line(1.0, [0.0; 2], &s, &s, &latest, (0, 1));
        assert!(l.contains("10.00 psf") && l.contains("T  20.0 C"), "{l}");
        let l = status_line(1.0, [0.0; 2], &s, &s, &Latest { stale: [false, true], ..latest }, (0, 1));
        assert!(l.contains("TUNNEL DISCONNECTED") && !l.contains("psf"), "{l}");
    }
}
