//! Reading the XML of an ATI `.cal` file into what it says, as written.
//!
//! A `.cal` file is a small XML document: an `<FTSensor>` whose first
//! `<Calibration>` holds six `<Axis>` (version 1.0) or `<UserAxis>` (1.1)
//! rows and, optionally, a `<BasicTransform>` and temperature-compensation
//! slopes. This walk keeps those elements and their attributes with the
//! line each was on, refuses XML that is not well-formed (naming the line,
//! and saying so when the file is truncated) and files that are not ATI
//! calibrations; what the values mean is the business of the parent module.
//! Lines are counted forward as the walk goes ([`Lines`]), so a file of any
//! size costs one pass.

use quick_xml::events::{BytesStart, Event};

use super::{AXES, parse_array};

/// What is wrong in a `.cal` file, naming the line and element;
/// [`super::Calibration::parse`] adds the file to make a [`super::CalError`].
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub(super) struct Problem(pub(super) String);

impl From<String> for Problem {
    fn from(s: String) -> Problem {
        Problem(s)
    }
}

impl From<&str> for Problem {
    fn from(s: &str) -> Problem {
        Problem(s.to_owned())
    }
}

/// Attributes of one element, looked up by name, with located errors.
pub(super) struct Attrs {
    element: String,
    line: usize,
    pairs: Vec<(String, String)>,
}

impl Attrs {
    pub(super) fn get(&self, key: &str) -> Option<&str> {
        self.pairs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
    pub(super) fn what(&self) -> String {
        format!("line {}: <{}>", self.line, self.element)
    }
    pub(super) fn req(&self, key: &str) -> Result<&str, Problem> {
        self.get(key).ok_or_else(|| Problem(format!("{}: attribute `{key}` is missing", self.what())))
    }
    pub(super) fn num(&self, key: &str, default: Option<f64>) -> Result<f64, Problem> {
        match (self.get(key), default) {
            (None, Some(d)) => Ok(d),
            (None, None) => {
                Err(Problem(format!("{}: attribute `{key}` is missing (expected a number)", self.what())))
            }
            (Some(s), _) => match s.trim().parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                _ => Err(Problem(format!("{}: attribute `{key}` is `{s}`, expected a number", self.what()))),
            },
        }
    }
    fn list6(&self, key: &str) -> Result<[f64; 6], Problem> {
        let s = self.req(key)?;
        Ok(parse_array(s).map_err(|e| format!("{}: attribute `{key}`: {e}", self.what()))?)
    }
}

/// One `Axis` or `UserAxis` row as written.
pub(super) struct RawAxis {
    pub(super) values: [f64; 6],
    pub(super) max: f64,
    pub(super) scale: f64,
}

/// What a `.cal` file holds, as written: the `<FTSensor>` and its first
/// `<Calibration>` (both present, or the file was refused), and the
/// elements of that calibration, each as found or absent.
pub(super) struct Raw {
    pub(super) sensor: Attrs,
    pub(super) calibration: Attrs,
    pub(super) found: Found,
}

/// The elements of the first `<Calibration>` found so far.
#[derive(Default)]
pub(super) struct Found {
    pub(super) axes: [Option<RawAxis>; 6],
    pub(super) user_axes: [Option<RawAxis>; 6],
    pub(super) basic: Option<Attrs>,
    pub(super) bias_slope: Option<[f64; 6]>,
    pub(super) gain_slope: Option<[f64; 6]>,
    pub(super) thermistor: Option<f64>,
}

/// Line numbers of byte offsets, counted forward from the last one asked
/// for, so that naming the line of every element stays linear in the file.
struct Lines<'a> {
    text: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Lines<'a> {
    fn new(text: &'a str) -> Lines<'a> {
        Lines { text: text.as_bytes(), pos: 0, line: 1 }
    }

    /// The 1-based line of byte offset `pos`.
    fn at(&mut self, pos: u64) -> usize {
        let end = (pos as usize).min(self.text.len());
        if end < self.pos {
            // Backwards (not expected from the reader): count afresh.
            self.pos = 0;
            self.line = 1;
        }
        self.line += memchr::memchr_iter(b'\n', &self.text[self.pos..end]).count();
        self.pos = end;
        self.line
    }
}

fn attrs_of(e: &BytesStart<'_>, line: usize) -> Result<Attrs, Problem> {
    let element = e.name().as_ref().to_owned();
    let mut pairs = Vec::new();
    for a in e.attributes() {
        let a = a.map_err(|err| format!("line {line}: <{element}>: malformed attribute: {err}"))?;
        let key = a.key.as_ref().to_owned();
        let value = a
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|err| format!("line {line}: <{element}>: attribute `{key}`: {err}"))?
            .into_owned();
        pairs.push((key, value));
    }
    Ok(Attrs { element, line, pairs })
}

/// The walk over the XML: where it is, and what it has found.
#[derive(Default)]
struct Walk {
    /// The names of the open elements, outermost first.
    stack: Vec<String>,
    /// `<Calibration>` elements seen (only the first is read, as ATI's library does).
    calibrations: usize,
    /// `</FTSensor>` has been read: nothing may follow.
    closed_root: bool,
    sensor: Option<Attrs>,
    calibration: Option<Attrs>,
    found: Found,
}

impl Walk {
    /// A closing tag: it must close the innermost open element.
    fn end(&mut self, name: String, line: usize) -> Result<(), Problem> {
        match self.stack.pop() {
            Some(open) if open == name => {}
            Some(open) => {
                return Err(Problem(format!("line {line}: </{name}> closes <{open}>; the XML is malformed")));
            }
            None => return Err(Problem(format!("line {line}: </{name}> without an opening tag"))),
        }
        if self.stack.is_empty() {
            self.closed_root = true;
        }
        Ok(())
    }

    /// An opening or empty tag at `line`: kept if it is one wtdaq reads.
    fn start(&mut self, e: &BytesStart<'_>, empty: bool, line: usize) -> Result<(), Problem> {
        let name = e.name().as_ref().to_owned();
        if self.closed_root {
            return Err(Problem(format!("line {line}: <{name}> after the end of <FTSensor>")));
        }
        let parent = self.stack.last().map(String::as_str);
        let in_first_cal = parent == Some("Calibration") && self.calibrations == 1;
        let f = &mut self.found;
        match (parent, name.as_str()) {
            (None, "FTSensor") => self.sensor = Some(attrs_of(e, line)?),
            (None, other) => {
                return Err(Problem(format!(
                    "line {line}: the root element is <{other}>, expected <FTSensor>"
                )));
            }
            (Some("FTSensor"), "Calibration") => {
                self.calibrations += 1;
                if self.calibrations == 1 {
                    self.calibration = Some(attrs_of(e, line)?);
                }
            }
            (Some("Calibration"), "Axis" | "UserAxis") if in_first_cal => {
                f.axis(attrs_of(e, line)?, &name)?
            }
            (Some("Calibration"), "BasicTransform") if in_first_cal => f.basic = Some(attrs_of(e, line)?),
            (Some("Calibration"), "BiasSlope") if in_first_cal => {
                f.bias_slope = Some(attrs_of(e, line)?.list6("values")?);
            }
            (Some("Calibration"), "GainSlope") if in_first_cal => {
                f.gain_slope = Some(attrs_of(e, line)?.list6("values")?);
            }
            (Some("Calibration"), "Thermistor") if in_first_cal => {
                f.thermistor = Some(attrs_of(e, line)?.num("value", None)?);
            }
            _ => {}
        }
        if !empty {
            self.stack.push(name);
        }
        Ok(())
    }

    /// The end of the file: every element closed, an `<FTSensor>` with a `<Calibration>` read.
    fn finish(self) -> Result<Raw, Problem> {
        if let Some(open) = self.stack.last() {
            return Err(Problem(format!("the file ends inside <{open}>: it is truncated")));
        }
        let sensor = self.sensor.ok_or("no <FTSensor> element: not an ATI calibration file")?;
        let calibration = self.calibration.ok_or("<FTSensor> has no <Calibration> element")?;
        Ok(Raw { sensor, calibration, found: self.found })
    }
}

impl Found {
    /// An `<Axis>` (`element` "Axis") or `<UserAxis>` row.
    fn axis(&mut self, a: Attrs, element: &str) -> Result<(), Problem> {
        let axis_name = a.req("Name")?.trim().to_owned();
        let idx = AXES.iter().position(|x| x.eq_ignore_ascii_case(&axis_name)).ok_or_else(|| {
            format!("{}: axis `{axis_name}` is not one of Fx, Fy, Fz, Tx, Ty, Tz", a.what())
        })?;
        let user = element == "UserAxis";
        let scale = if user { 1.0 } else { a.num("scale", Some(1.0))? };
        if scale == 0.0 {
            return Err(Problem(format!("{}: attribute `scale` is 0, expected a non-zero number", a.what())));
        }
        let ax = RawAxis { values: a.list6("values")?, max: a.num("max", None)?, scale };
        let slot = if user { &mut self.user_axes[idx] } else { &mut self.axes[idx] };
        if slot.is_some() {
            return Err(Problem(format!("{}: axis {} appears twice", a.what(), AXES[idx])));
        }
        *slot = Some(ax);
        Ok(())
    }
}

/// Walk the XML of a `.cal` file, keeping the elements wtdaq reads and
/// refusing a file that is not well-formed or not an ATI calibration.
pub(super) fn read_raw(text: &str) -> Result<Raw, Problem> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = quick_xml::Reader::from_str(text);
    let mut lines = Lines::new(text);
    let mut walk = Walk::default();
    loop {
        let before = reader.buffer_position();
        let ev = reader.read_event().map_err(|e| {
            use quick_xml::errors::{Error, SyntaxError as S};
            let cut = match &e {
                Error::Syntax(s) => !matches!(s, S::InvalidBangMarkup),
                _ => false,
            };
            let at = lines.at(reader.error_position().max(before));
            let hint = if cut { " (the file ends inside markup: it is truncated)" } else { "" };
            format!("line {at}: not well-formed XML: {e}{hint}")
        })?;
        let line = lines.at(before);
        match &ev {
            Event::Start(e) => walk.start(e, false, line)?,
            Event::Empty(e) => walk.start(e, true, line)?,
            Event::End(e) => walk.end(e.name().as_ref().to_owned(), line)?,
            Event::Eof => break,
            _ => {}
        }
    }
    walk.finish()
}
