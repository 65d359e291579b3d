//! What the console tells the operator beside the numbers (docs/live.md,
//! docs/contracts.md §7): the one instruction to follow now, the wind-off
//! windows that open and close a run counted down, how near the load cell
//! is to its rated load, and which instrument each stream is and in what
//! state.
//!
//! The wind is *off* while the 1 s running mean of q is below the tunnel's
//! `wind_off_q_pa`, the reduction's own test for a wind-off zero window
//! (docs/reduction.md). The opening window runs from the start of the run
//! until the wind first comes on; the closing one is any wind-off stretch
//! once the wind has been on and the schedule (if any) is done. Each is
//! asked to last the schedule's `wind_off_s` (without a schedule, the
//! planner's default), the time `wtdaq plan` set aside for it.

use serde_json::{Value, json};

use super::{STEADY_MIN_S, num};
use crate::plan::DEFAULT_WIND_OFF_S;
use crate::record::RunMeta;
use crate::reduce::live::TunnelBin;

/// The wind-off state, moved on by the complete tunnel bins as recorded.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct WindTrack {
    /// Complete bins looked at so far.
    tracked: usize,
    /// The wind has been on since the run started.
    pub was_on: bool,
    /// The start of the current wind-off stretch, run time s (`None` while on).
    off_since_s: Option<f64>,
    /// How long the opening wind-off lasted, s (known once the wind came on).
    pub opening_s: Option<f64>,
    /// The end of the last complete bin with samples, run time s.
    t_s: f64,
    /// Whether any complete bin had samples.
    seen: bool,
}

impl WindTrack {
    /// Look at every tunnel bin completed since the last call (the last bin
    /// is still filling). A bin without samples (a gap) changes nothing.
    pub(super) fn advance(&mut self, bins: &[TunnelBin], bin_s: f64, wind_off_q_pa: f64) {
        let per_s = ((STEADY_MIN_S / bin_s).round() as usize).max(1);
        let complete = bins.len().saturating_sub(1);
        for k in self.tracked..complete {
            if bins[k].n == 0 {
                continue;
            }
            // The 1 s running mean of q ending with this bin.
            let window = &bins[(k + 1).saturating_sub(per_s)..=k];
            let (sum, n) =
                window.iter().filter(|b| b.n > 0).fold((0.0, 0usize), |(s, n), b| (s + b.q_pa(), n + 1));
            let q_pa = sum / n as f64;
            let t0 = k as f64 * bin_s;
            if q_pa.abs() < wind_off_q_pa {
                // The opening window starts with the run.
                let start = if self.was_on { t0 } else { 0.0 };
                self.off_since_s.get_or_insert(start);
            } else {
                if !self.was_on {
                    self.opening_s = Some(self.off_since_s.map_or(0.0, |s| t0 - s));
                }
                self.was_on = true;
                self.off_since_s = None;
            }
            self.t_s = (k + 1) as f64 * bin_s;
            self.seen = true;
        }
        self.tracked = self.tracked.max(complete);
    }

    /// Whether the wind is off now (`None` before any tunnel sample).
    pub(super) fn is_off(&self) -> Option<bool> {
        self.seen.then_some(self.off_since_s.is_some())
    }

    /// How long the wind has been off, s (0 while it is on).
    pub(super) fn off_s(&self) -> f64 {
        self.off_since_s.map_or(0.0, |s| (self.t_s - s).max(0.0))
    }
}

/// Which wind-off window the run is in, if any.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Phase {
    /// Before the wind first comes on.
    Opening,
    /// After the wind has been on, with the schedule done (or none).
    Closing,
}

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Phase::Opening => "opening",
            Phase::Closing => "closing",
        }
    }
}

/// The wind-off window the console counts down: its phase, the time it
/// should last, how long the wind has been off, and what is left.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct WindOffWindow {
    pub phase: Phase,
    pub need_s: f64,
    pub off_s: f64,
    pub remaining_s: f64,
}

impl WindOffWindow {
    /// The window `wind` is in: opening before the wind has been on, closing
    /// once it has and `schedule_done` (true for a run without a schedule).
    pub(super) fn of(
        wind: &WindTrack,
        wind_off_s: Option<f64>,
        schedule_done: bool,
    ) -> Option<WindOffWindow> {
        let phase = if !wind.was_on {
            Phase::Opening
        } else if schedule_done {
            Phase::Closing
        } else {
            return None;
        };
        let need_s = wind_off_s.unwrap_or(DEFAULT_WIND_OFF_S);
        let off_s = wind.off_s();
        Some(WindOffWindow { phase, need_s, off_s, remaining_s: (need_s - off_s).max(0.0) })
    }

    pub(super) fn to_json(self, wind: &WindTrack) -> Value {
        json!({
            "phase": self.phase.name(),
            "need_s": num(self.need_s),
            "off_s": num(self.off_s),
            "remaining_s": num(self.remaining_s),
            "done": self.remaining_s <= 0.0 && wind.is_off() == Some(true),
            "opening_s": wind.opening_s.map_or(Value::Null, num),
        })
    }
}

/// What the set-point tracker says now, as the instruction needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Step {
    /// No schedule.
    None,
    /// Set-point to reach or hold: its q in psf, whether q is there, the hold left, s.
    At { q_psf: f64, holding: bool, remaining_s: f64 },
    /// Every set-point done.
    Done,
}

impl Step {
    /// From the status's `setpoint` object (`null` without a schedule).
    pub(super) fn of(setpoint: &Value) -> Step {
        if setpoint.is_null() {
            Step::None
        } else if setpoint["done"] == true {
            Step::Done
        } else {
            Step::At {
                q_psf: setpoint["q_psf"].as_f64().unwrap_or(f64::NAN),
                holding: setpoint["at_setpoint"] == true,
                remaining_s: setpoint["remaining"].as_f64().unwrap_or(0.0),
            }
        }
    }
}

/// Whole seconds left, rounded up (so "1 s" shows until it is done).
fn secs(x: f64) -> f64 {
    x.max(0.0).ceil()
}

/// The one thing to do now, as the console shows it in its largest text.
/// `tunnel_state` is the tunnel stream's state (`stream_state`).
pub(super) fn instruction(
    tunnel_state: &str,
    window: Option<WindOffWindow>,
    off: bool,
    step: Step,
) -> String {
    match tunnel_state {
        "connected" => {}
        "waiting" => return "waiting for the tunnel's first sample".into(),
        _ => return "no tunnel data: check the tunnel's connection".into(),
    }
    if let Some(w) = window {
        let left = secs(w.remaining_s);
        match w.phase {
            Phase::Opening if w.remaining_s > 0.0 => {
                let then = match step {
                    Step::At { q_psf, .. } => format!("set q to {q_psf:.2} psf"),
                    _ => "start the wind".into(),
                };
                return format!("keep the wind off {left:.0} s more, then {then}");
            }
            Phase::Opening if step == Step::None => return "opening zero taken: start the wind".into(),
            // The opening zero is taken: on to the first set-point.
            Phase::Opening => {}
            Phase::Closing if off && w.remaining_s > 0.0 => {
                return format!("keep the wind off {left:.0} s more, then stop");
            }
            Phase::Closing if off => return "closing zero taken: stop the run".into(),
            Phase::Closing if step == Step::Done => {
                return format!(
                    "schedule done: wind off for {:.0} s (the closing zero), then stop",
                    w.need_s
                );
            }
            Phase::Closing => {
                return format!("run the tunnel; end with the wind off {:.0} s (the closing zero)", w.need_s);
            }
        }
    }
    match step {
        Step::At { q_psf, holding: true, remaining_s } => {
            format!("hold q at {q_psf:.2} psf: {:.0} s to go", secs(remaining_s))
        }
        Step::At { q_psf, .. } => format!("set q to {q_psf:.2} psf"),
        _ => "run the tunnel".into(),
    }
}

/// Channel names and units, in the order of `load_pct`.
const CHANNELS: [(&str, &str); 6] =
    [("Fx", "N"), ("Fy", "N"), ("Fz", "N"), ("Tx", "N·m"), ("Ty", "N·m"), ("Tz", "N·m")];

/// The channel nearest its rated load: its name, % of rated, the headroom
/// left in % and in its unit. `null` when no channel's share is known.
pub(super) fn load_max(load_pct: &[Option<f64>; 6], range: &[f64; 6]) -> Value {
    let best = (0..6)
        .filter_map(|i| load_pct[i].filter(|p| p.is_finite()).map(|p| (i, p)))
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let Some((i, pct)) = best else { return Value::Null };
    let (name, unit) = CHANNELS[i];
    let headroom_pct = (100.0 - pct).max(0.0);
    json!({
        "channel": name,
        "index": i,
        "pct": num(pct),
        "headroom_pct": num(headroom_pct),
        "headroom": num(range[i] * headroom_pct / 100.0),
        "unit": unit,
    })
}

/// The instrument of stream `i` (0 load cell, 1 tunnel) from the run's
/// `loadcell_uri` / `tunnel_uri` keys: the address without its parameters
/// (`daqmx:Dev1/ai0:5`, `netft://192.168.1.1:49152`) and its scheme.
pub(super) fn source_of(meta: &RunMeta, i: usize) -> (Value, Value) {
    let key = if i == 0 { "loadcell_uri" } else { "tunnel_uri" };
    let Some(uri) = meta.extra.get(key).and_then(|v| v.as_str()) else { return (Value::Null, Value::Null) };
    let source = uri.split('?').next().unwrap_or(uri);
    let kind = source.split(':').next().unwrap_or(source);
    (json!(source), json!(kind))
}

/// The rate the instrument runs at, Hz: for a `daqmx:` device its coerced
/// sample clock over the scans averaged into one sample, else the run's
/// nominal rate (`loadcell_rate_hz` / `tunnel_rate_hz`); `null` if unknown.
pub(super) fn device_rate_hz(meta: &RunMeta, i: usize) -> Value {
    let key = if i == 0 { "loadcell_daqmx" } else { "tunnel_daqmx" };
    if let Some(t) = meta.extra.get(key).and_then(|v| v.as_table()) {
        let clock = t.get("clock_hz").and_then(|v| v.as_float());
        let avg = t.get("samples_averaged").and_then(|v| v.as_integer()).filter(|&n| n > 0).unwrap_or(1);
        return clock.map_or(Value::Null, |hz| num(hz / avg as f64));
    }
    let hz = if i == 0 { meta.loadcell_rate_hz } else { meta.tunnel_rate_hz };
    if hz > 0.0 { num(hz) } else { Value::Null }
}

/// A stream's state: `connected` (a sample within the last second),
/// `stalled` (samples before, none for a second or more) or `waiting`
/// (none yet); and the seconds since its last sample.
pub(super) fn stream_state(silent_s: Option<f64>, stale_s: f64) -> (&'static str, Value) {
    match silent_s {
        None => ("waiting", Value::Null),
        Some(s) if s < stale_s => ("connected", num(s)),
        Some(s) => ("stalled", num(s)),
    }
}

#[cfg(test)]
mod tests {
    use super::super::schedule::tests::bins_of;
    use super::*;
    use crate::record::TunnelSample;

    #[test]
    fn the_wind_off_windows_follow_the_one_second_mean_of_q() {
        // 5 s off (noise under 1.5 Pa), 5 s at 300 Pa, 3 s off, one bin filling.
        let mut q: Vec<f64> = (0..50).map(|k| if k % 2 == 0 { 1.2 } else { -1.2 }).collect();
        q.extend(std::iter::repeat_n(300.0, 50));
        q.extend(std::iter::repeat_n(0.3, 30));
        q.push(300.0);
        let bins = bins_of(&q);
        let mut w = WindTrack::default();
        w.advance(&bins[..40], 0.1, 1.5);
        assert_eq!(w.is_off(), Some(true));
        assert!(!w.was_on);
        assert!((w.off_s() - 3.9).abs() < 1e-9, "{}", w.off_s());
        let open = WindOffWindow::of(&w, Some(15.0), false).unwrap();
        assert_eq!(open.phase, Phase::Opening);
        assert!((open.remaining_s - 11.1).abs() < 1e-9);
        // Fed in pieces or at once, the tracker ends the same.
        w.advance(&bins[..77], 0.1, 1.5);
        w.advance(&bins, 0.1, 1.5);
        let mut once = WindTrack::default();
        once.advance(&bins, 0.1, 1.5);
        assert_eq!(w, once);
        assert!(w.was_on);
        // The 1 s mean crosses 1.5 Pa in the first bin at 300 Pa.
        assert!((w.opening_s.unwrap() - 5.0).abs() < 1e-9, "{:?}", w.opening_s);
        assert_eq!(w.is_off(), Some(true));
        // The 1 s mean falls under 1.5 Pa once all ten bins are off: 9 bins after the drop.
        assert!((w.off_s() - 2.1).abs() < 1e-9, "{}", w.off_s());
        assert!(WindOffWindow::of(&w, Some(15.0), false).is_none(), "mid-schedule: no closing window");
        let close = WindOffWindow::of(&w, None, true).unwrap();
        assert_eq!(close.phase, Phase::Closing);
        assert_eq!(close.need_s, DEFAULT_WIND_OFF_S);
        // One noisy 0.1 s bin of 5 Pa leaves the wind off: its 1 s mean is 0.5 Pa.
        let mut spike = vec![0.0; 30];
        spike[20] = 5.0;
        let mut s = WindTrack::default();
        s.advance(&bins_of(&spike), 0.1, 1.5);
        assert_eq!((s.was_on, s.is_off()), (false, Some(true)));
        assert!((s.off_s() - 2.9).abs() < 1e-9);
    }

    #[test]
    fn the_instruction_names_the_next_thing_to_do() {
        let w = |phase, off_s: f64| {
            Some(WindOffWindow { phase, need_s: 15.0, off_s, remaining_s: (15.0 - off_s).max(0.0) })
        };
        let at = Step::At { q_psf: 5.508, holding: false, remaining_s: 20.0 };
        assert_eq!(
            instruction("connected", w(Phase::Opening, 4.2), true, at),
            "keep the wind off 11 s more, then set q to 5.51 psf"
        );
        assert_eq!(
            instruction("connected", w(Phase::Opening, 4.2), true, Step::None),
            "keep the wind off 11 s more, then start the wind"
        );
        assert_eq!(instruction("connected", w(Phase::Opening, 15.0), true, at), "set q to 5.51 psf");
        assert_eq!(instruction("connected", None, false, at), "set q to 5.51 psf");
        let holding = Step::At { q_psf: 5.508, holding: true, remaining_s: 11.3 };
        assert_eq!(instruction("connected", None, false, holding), "hold q at 5.51 psf: 12 s to go");
        assert_eq!(
            instruction("connected", w(Phase::Closing, 0.0), false, Step::Done),
            "schedule done: wind off for 15 s (the closing zero), then stop"
        );
        assert_eq!(
            instruction("connected", w(Phase::Closing, 5.0), true, Step::Done),
            "keep the wind off 10 s more, then stop"
        );
        assert_eq!(
            instruction("connected", w(Phase::Closing, 15.0), true, Step::None),
            "closing zero taken: stop the run"
        );
        assert_eq!(instruction("waiting", None, false, at), "waiting for the tunnel's first sample");
        assert_eq!(
            instruction("stalled", w(Phase::Opening, 1.0), true, at),
            "no tunnel data: check the tunnel's connection"
        );
    }

    #[test]
    fn the_largest_share_of_the_rated_load_and_its_headroom() {
        let range = [330.0, 330.0, 990.0, 30.0, 30.0, 30.0];
        let pct = [Some(0.2), Some(3.0), None, Some(1.0), Some(f64::NAN), Some(0.0)];
        let m = load_max(&pct, &range);
        assert_eq!(m["channel"], "Fy");
        assert_eq!(m["unit"], "N");
        assert_eq!(m["pct"], 3.0);
        assert_eq!(m["headroom_pct"], 97.0);
        assert!((m["headroom"].as_f64().unwrap() - 320.1).abs() < 1e-9, "{m}");
        let torque = load_max(&[Some(0.0), None, None, None, Some(120.0), None], &range);
        assert_eq!((torque["channel"].as_str(), torque["unit"].as_str()), (Some("Ty"), Some("N·m")));
        assert_eq!(torque["headroom"], 0.0, "saturated: no headroom, not a negative one");
        assert!(load_max(&[None; 6], &range).is_null());
    }

    /// A console for a tare run with this schedule (`None`: none) and meta keys.
    fn console(
        schedule: Option<&str>,
        meta_of: impl FnOnce(&mut RunMeta),
    ) -> std::sync::Arc<super::super::Console> {
        let mut meta = RunMeta::new("r1".parse().unwrap(), crate::record::RunKind::Tare, "sting");
        meta_of(&mut meta);
        let setup = super::super::ConsoleSetup {
            meta,
            tunnel: crate::config::TunnelConfig::ncsu(),
            models: crate::config::ModelCatalogue::builtin(),
            tare: None,
            schedule: schedule
                .map(|s| crate::plan::Schedule::parse(s, std::path::Path::new("s.toml")).unwrap()),
        };
        let stats = [std::sync::Arc::default(), std::sync::Arc::default()];
        super::super::Console::new(setup, crate::acquire::clock::RunClock::new(), stats)
    }

    /// 100 Hz tunnel samples from `t0_s` for `dur_s` at this q, and load-cell samples with this Fy.
    fn feed(c: &super::super::Console, t0_s: f64, dur_s: f64, q_pa: f64, fy_n: f64) {
        let n = (dur_s * 100.0).round() as usize;
        let k0 = (t0_s * 100.0).round() as usize;
        let tn: Vec<TunnelSample> = (k0..k0 + n)
            .map(|k| TunnelSample {
                t_s: k as f64 * 0.01,
                seq: None,
                q_pa,
                t_k: 293.0,
                rho_kgm3: 1.2,
                v_ms: 1.0,
            })
            .collect();
        let lc: Vec<crate::record::LoadcellSample> = (k0..k0 + n)
            .map(|k| crate::record::LoadcellSample {
                t_s: k as f64 * 0.01,
                seq: k as u64,
                ft: [0.0, fy_n, 0.0, 0.0, 0.0, 0.0],
                status: None,
                gauges_v: None,
            })
            .collect();
        c.loadcell(&lc);
        c.tunnel(&tn);
    }

    /// Each stream's instrument (address, kind, the device's coerced rate)
    /// and its state, and the load nearest its rating, in `/api/status`.
    #[test]
    fn the_status_names_each_instrument_its_rate_and_state() {
        let c = console(None, |m| {
            let t = |s: &str| toml::Value::String(s.into());
            m.extra.insert("loadcell_uri".into(), t("daqmx:Dev1/ai0:5?rate=1000&cal=cell.cal"));
            m.extra.insert("tunnel_uri".into(), t("tcp://10.0.0.5:4001?format=tunnel-text"));
            let mut d = toml::Table::new();
            d.insert("device".into(), t("Dev1"));
            // NI-DAQmx coerced the asked-for 1000 Hz to the device's nearest clock.
            d.insert("clock_hz".into(), toml::Value::Float(1001.5));
            d.insert("samples_averaged".into(), toml::Value::Integer(1));
            m.extra.insert("loadcell_daqmx".into(), toml::Value::Table(d));
            (m.loadcell_rate_hz, m.tunnel_rate_hz) = (1000.0, 100.0);
        });
        let st = c.status();
        let (lc, tn) = (&st["loadcell"], &st["tunnel"]);
        assert_eq!(lc["source"], "daqmx:Dev1/ai0:5", "{st}");
        assert_eq!(lc["source_kind"], "daqmx");
        assert_eq!(lc["device_rate_hz"], 1001.5, "the coerced clock, not the 1000 Hz asked for");
        assert_eq!(
            (tn["source"].as_str(), tn["source_kind"].as_str()),
            (Some("tcp://10.0.0.5:4001"), Some("tcp"))
        );
        assert_eq!(tn["device_rate_hz"], 100.0);
        for s in [lc, tn] {
            assert_eq!(
                (s["state"].as_str(), s["connected"].as_bool()),
                (Some("waiting"), Some(false)),
                "{st}"
            );
            assert!(s["silent_s"].is_null());
        }
        assert!(st["load_max"].is_null() && st["wind_off"].is_null(), "nothing known yet: {st}");
        assert_eq!(st["load_range"][1], 130.0, "the tunnel file's rated Fy, N");

        // 3 s wind-off with 13 N of Fy (10 % of the rated 130 N).
        feed(&c, 0.0, 3.0, 0.0, 13.0);
        let now = std::time::Instant::now();
        let st = c.status_at(now);
        assert_eq!(st["loadcell"]["state"], "connected", "{st}");
        assert!(st["loadcell"]["silent_s"].as_f64().unwrap() < 1.0);
        let m = &st["load_max"];
        assert_eq!((m["channel"].as_str(), m["unit"].as_str()), (Some("Fy"), Some("N")), "{st}");
        assert!((m["pct"].as_f64().unwrap() - 10.0).abs() < 1e-9, "{m}");
        assert!((m["headroom"].as_f64().unwrap() - 117.0).abs() < 1e-9, "{m}");
        assert_eq!(st["wind_off"], true);
        assert_eq!(st["wind_off_q_pa"], 1.5, "the tunnel file's threshold");
        // Two seconds later with nothing new: stalled, and nothing claimed of the wind.
        let st = c.status_at(now + std::time::Duration::from_secs(2));
        for s in ["loadcell", "tunnel"] {
            assert_eq!(st[s]["state"], "stalled", "{st}");
            assert!(st[s]["silent_s"].as_f64().unwrap() >= 2.0);
        }
        assert!(st["wind_off"].is_null() && st["load_max"].is_null(), "{st}");
        assert_eq!(st["instruction"], "no tunnel data: check the tunnel's connection");
    }

    /// A schedule-driven run from the opening wind-off to the closing one:
    /// the instruction and the wind-off window at each step.
    #[test]
    fn the_instruction_walks_a_schedule_from_wind_off_to_wind_off() {
        let c = console(
            Some(
                "format = \"wtdaq-schedule/1\"\nwind_off_s = 4.0\ntransition_s = 1.0\n\
                 [[setpoint]]\nq_pa = 263.8\nhold_s = 2.0\n",
            ),
            |_| {},
        );
        let now = std::time::Instant::now;
        feed(&c, 0.0, 1.5, 0.0, 0.0);
        let st = c.status_at(now());
        assert_eq!(st["wind_off"], true);
        assert_eq!(st["steady"], true, "q = 0 held is steady too; the badge says WIND OFF: {st}");
        let w = &st["wind_off_window"];
        assert_eq!((w["phase"].as_str(), w["need_s"].as_f64()), (Some("opening"), Some(4.0)), "{st}");
        assert!((w["remaining_s"].as_f64().unwrap() - 2.6).abs() < 1e-9, "{w}");
        assert_eq!(st["instruction"], "keep the wind off 3 s more, then set q to 5.51 psf");
        feed(&c, 1.5, 3.0, 0.0, 0.0);
        assert_eq!(c.status_at(now())["instruction"], "set q to 5.51 psf");
        // The wind on and held: the hold counted down.
        feed(&c, 4.5, 1.5, 263.8, 0.0);
        let st = c.status_at(now());
        assert_eq!(st["wind_off"], false, "{st}");
        assert!(st["wind_off_window"].is_null(), "{st}");
        // Steady for 1.4 s of the 2 s hold.
        assert_eq!(st["instruction"], "hold q at 5.51 psf: 1 s to go", "{st}");
        feed(&c, 6.0, 2.0, 263.8, 0.0);
        let st = c.status_at(now());
        assert_eq!(st["setpoint"]["done"], true, "{st}");
        assert_eq!(st["instruction"], "schedule done: wind off for 4 s (the closing zero), then stop");
        let opening_s = st["wind_off_window"]["opening_s"].as_f64().unwrap();
        assert!((opening_s - 4.5).abs() < 1e-9, "the opening wind-off lasted to the first bin at q: {st}");
        // The wind off again: the closing window counted down, then done.
        feed(&c, 8.0, 2.5, 0.0, 0.0);
        let st = c.status_at(now());
        let w = &st["wind_off_window"];
        assert_eq!(w["phase"], "closing", "{st}");
        // The 1 s mean of q is under 1.5 Pa from 8.9 s; the last complete bin ends at 10.4 s.
        assert!((w["off_s"].as_f64().unwrap() - 1.5).abs() < 1e-9, "{w}");
        assert_eq!(st["instruction"], "keep the wind off 3 s more, then stop");
        feed(&c, 10.5, 3.0, 0.0, 0.0);
        let st = c.status_at(now());
        assert_eq!(st["wind_off_window"]["done"], true, "{st}");
        assert_eq!(st["instruction"], "closing zero taken: stop the run");
    }
}
