//! The kinds of event a run's `events.csv` holds (docs/contracts.md §1).
//!
//! An event is a line of the run's log book: the recording started or
//! stopped, the load cell was biased, samples were lost, a line was garbled,
//! the operator marked a steady stretch. The recorder writes them, the
//! reduction reads `mark`s and `gap`s, the report draws them on the run
//! figures and the live console streams them. [`EventKind`] is the one list
//! of their names, so that a misspelt kind is a compile error rather than a
//! silently ignored event; a kind this build does not know (written by a
//! newer wtdaq or by hand) is kept as [`EventKind::Other`], never refused.

use std::fmt;
use std::str::FromStr;

/// What an event says happened.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum EventKind {
    /// The recording started (detail: the instruments' addresses).
    Start,
    /// The recording stopped (detail: why).
    Stop,
    /// The load cell was biased (tared) in gauge space.
    Bias,
    /// The operator marked the start or end of a steady stretch (detail `start`/`end`).
    Mark,
    /// Samples were lost (detail: how many, on which stream).
    Gap,
    /// A sample's sequence number repeated.
    Duplicate,
    /// The connection to an instrument dropped.
    Disconnect,
    /// The connection to an instrument came back.
    Reconnect,
    /// A load reached the calibration's range.
    Saturation,
    /// The instrument reported that it overran its own buffer.
    Overrun,
    /// An instrument could not be read (the stream may have ended).
    Error,
    /// A text line could not be parsed and was dropped.
    BadLine,
    /// A binary frame failed its CRC and was dropped.
    Crc,
    /// A record was parsed but held a non-finite or impossible value and was dropped.
    BadRecord,
    /// The instrument's status word flagged a condition.
    Status,
    /// Anything else worth knowing.
    Info,
    /// A set-point of the run's schedule was held, or left before its hold was complete.
    Setpoint,
    /// A kind this build does not know, kept as written.
    Other(String),
}

impl EventKind {
    /// Every kind this build knows, in the order of the contract.
    pub const KNOWN: [EventKind; 17] = [
        EventKind::Start,
        EventKind::Stop,
        EventKind::Bias,
        EventKind::Mark,
        EventKind::Gap,
        EventKind::Duplicate,
        EventKind::Disconnect,
        EventKind::Reconnect,
        EventKind::Saturation,
        EventKind::Overrun,
        EventKind::Error,
        EventKind::BadLine,
        EventKind::Crc,
        EventKind::BadRecord,
        EventKind::Status,
        EventKind::Info,
        EventKind::Setpoint,
    ];

    /// The name written in `events.csv`.
    pub fn as_str(&self) -> &str {
        match self {
            EventKind::Start => "start",
            EventKind::Stop => "stop",
            EventKind::Bias => "bias",
            EventKind::Mark => "mark",
            EventKind::Gap => "gap",
            EventKind::Duplicate => "duplicate",
            EventKind::Disconnect => "disconnect",
            EventKind::Reconnect => "reconnect",
            EventKind::Saturation => "saturation",
            EventKind::Overrun => "overrun",
            EventKind::Error => "error",
            EventKind::BadLine => "bad_line",
            EventKind::Crc => "crc",
            EventKind::BadRecord => "bad_record",
            EventKind::Status => "status",
            EventKind::Info => "info",
            EventKind::Setpoint => "setpoint",
            EventKind::Other(s) => s,
        }
    }
}

impl FromStr for EventKind {
    type Err = std::convert::Infallible;

    /// Never fails: a known name in any case (`MARK` from a hand-written
    /// log) is that kind; an unknown name becomes [`EventKind::Other`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let known = Self::KNOWN.iter().find(|k| k.as_str().eq_ignore_ascii_case(s));
        Ok(known.cloned().unwrap_or_else(|| EventKind::Other(s.to_owned())))
    }
}

impl From<&str> for EventKind {
    fn from(s: &str) -> Self {
        match s.parse() {
            Ok(k) => k,
            Err(never) => match never {},
        }
    }
}

/// `kind == "gap"` compares the written name, as for a `String`.
impl PartialEq<str> for EventKind {
    fn eq(&self, other: &str) -> bool {
        self.as_str() == other
    }
}

impl PartialEq<&str> for EventKind {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

impl fmt::Display for EventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl serde::Serialize for EventKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_known_kind_round_trips_and_names_are_unique() {
        let mut names: Vec<&str> = EventKind::KNOWN.iter().map(EventKind::as_str).collect();
        for k in &EventKind::KNOWN {
            assert_eq!(EventKind::from(k.as_str()), *k);
            assert_eq!(k.to_string(), k.as_str());
        }
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), EventKind::KNOWN.len());
    }

    #[test]
    fn an_unknown_kind_is_kept_as_written() {
        let k: EventKind = "lightning".parse().unwrap();
        assert_eq!(k, EventKind::Other("lightning".into()));
        assert_eq!(k.as_str(), "lightning");
        assert_eq!(EventKind::from("Mark"), EventKind::Mark, "a hand-written log may capitalise");
        assert_eq!(serde_json::to_string(&EventKind::BadRecord).unwrap(), "\"bad_record\"");
    }
}
