//! Splitting a byte stream into text lines, bounded (the text protocols of
//! docs/contracts.md §2.2–2.4).
//!
//! Serial ports and TCP sockets hand over arbitrary chunks; the text
//! protocols (`ati-ascii`, `gauge-text`, `tunnel-text`) are line based. The
//! splitter keeps the unfinished tail between chunks, accepts LF or CR LF,
//! and refuses to grow without bound: a "line" longer than [`MAX_LINE`]
//! bytes (garbage, a wrong baud rate) is cut off and reported as bad.
//! The field helpers ([`fields`], [`float`], [`shorten`]) are shared by the
//! line parsers, so every text protocol names a bad field the same way.

/// The longest line accepted, in bytes.
pub const MAX_LINE: usize = 1024;

/// One line handed out by [`LineSplitter`].
#[derive(Debug, PartialEq, Eq)]
pub enum Line<'a> {
    /// A whole line without its terminator (may be empty).
    Text(&'a [u8]),
    /// More than [`MAX_LINE`] bytes without a line end: dropped.
    TooLong(usize),
}

/// Accumulates bytes and yields whole lines.
#[derive(Debug, Default)]
pub struct LineSplitter {
    tail: Vec<u8>,
    discarding: usize,
}

impl LineSplitter {
    /// An empty splitter.
    pub fn new() -> LineSplitter {
        LineSplitter::default()
    }

    /// Feed a chunk; `f` gets every line completed by it.
    pub fn feed(&mut self, mut chunk: &[u8], f: &mut impl FnMut(Line<'_>)) {
        while let Some(i) = memchr::memchr(b'\n', chunk) {
            let (head, rest) = (&chunk[..i], &chunk[i + 1..]);
            if self.discarding > 0 {
                f(Line::TooLong(self.discarding + head.len()));
                self.discarding = 0;
            } else if self.tail.is_empty() && head.len() > MAX_LINE {
                f(Line::TooLong(head.len()));
            } else if self.tail.is_empty() {
                f(Line::Text(strip_cr(head)));
            } else if self.tail.len() + head.len() > MAX_LINE {
                f(Line::TooLong(self.tail.len() + head.len()));
                self.tail.clear();
            } else {
                self.tail.extend_from_slice(head);
                f(Line::Text(strip_cr(&self.tail)));
                self.tail.clear();
            }
            chunk = rest;
        }
        if self.discarding > 0 {
            self.discarding += chunk.len();
        } else if self.tail.len() + chunk.len() > MAX_LINE {
            self.discarding = self.tail.len() + chunk.len();
            self.tail.clear();
        } else {
            self.tail.extend_from_slice(chunk);
        }
    }

    /// Drop any unfinished line (after a reconnect).
    pub fn reset(&mut self) {
        self.tail.clear();
        self.discarding = 0;
    }
}

fn strip_cr(b: &[u8]) -> &[u8] {
    b.strip_suffix(b"\r").unwrap_or(b)
}

/// Split a text line into comma-separated fields, trimming spaces.
pub fn fields(line: &str) -> impl Iterator<Item = &str> {
    line.split(',').map(str::trim)
}

/// The most characters of a received field or line quoted in a message.
pub const MAX_QUOTE: usize = 80;

/// `s` cut to [`MAX_QUOTE`] characters (with `…` if cut), for messages and
/// events: garbage from an instrument is never copied whole into a run.
pub fn shorten(s: &str) -> String {
    if s.len() > MAX_QUOTE { format!("{}…", &s[..s.floor_char_boundary(MAX_QUOTE)]) } else { s.to_owned() }
}

/// Why a text line of an instrument was refused, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LineError {
    /// A field the format requires is absent; `note` says how many there
    /// should be (empty when the caller has nothing to add).
    #[error("field `{field}` is missing{note}")]
    Missing {
        /// The field's name.
        field: String,
        /// A parenthesised hint such as ` (expected 7 fields)`, or empty.
        note: &'static str,
    },
    /// A field that does not parse as what the format says it holds.
    #[error("field `{field}` is `{value}`, expected {expected}")]
    Bad {
        /// The field's name.
        field: String,
        /// What was received, cut to [`MAX_QUOTE`] characters.
        value: String,
        /// What the field should hold.
        expected: &'static str,
    },
    /// A number outside the range the quantity can take.
    #[error("field `{field}` is {value}, {why}")]
    OutOfRange {
        /// The field's name.
        field: &'static str,
        /// The value received.
        value: f64,
        /// What is wrong with it.
        why: &'static str,
    },
    /// More fields than the format has.
    #[error("unexpected field `{value}` after {after} (expected {expected} fields)")]
    Extra {
        /// The first extra field, cut to [`MAX_QUOTE`] characters.
        value: String,
        /// The last field the format has.
        after: &'static str,
        /// How many fields the format has (`"7"`, `"at most 8"`).
        expected: &'static str,
    },
    /// A `*HH` checksum that is not two hex digits.
    #[error("checksum `*{0}` is not two hex digits")]
    ChecksumFormat(String),
    /// A checksum that does not match the line's bytes.
    #[error("checksum mismatch: line says {line:02X}, bytes give {bytes:02X}")]
    ChecksumMismatch {
        /// The checksum the line carries.
        line: u8,
        /// The checksum of the line's bytes.
        bytes: u8,
    },
}

/// Parse a finite float field, naming it in the error.
pub fn float(field: Option<&str>, name: &str) -> Result<f64, LineError> {
    let s = field.ok_or_else(|| LineError::Missing { field: name.to_owned(), note: "" })?;
    match fast_float2::parse::<f64, _>(s) {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(LineError::Bad { field: name.to_owned(), value: shorten(s), expected: "a finite number" }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn split(chunks: &[&[u8]]) -> Vec<String> {
        let mut s = LineSplitter::new();
        let mut out = Vec::new();
        for c in chunks {
            s.feed(c, &mut |l| {
                out.push(match l {
                    Line::Text(t) => String::from_utf8_lossy(t).into_owned(),
                    Line::TooLong(n) => format!("<too long {n}>"),
                })
            });
        }
        out
    }

    #[test]
    fn joins_chunks_and_strips_crlf() {
        assert_eq!(split(&[b"a,b\r\nc", b"d\n\nef", b"g\r", b"\n"]), vec!["a,b", "cd", "", "efg"]);
    }

    #[test]
    fn overlong_lines_are_cut_and_reported() {
        let big = vec![b'x'; MAX_LINE + 10];
        let out = split(&[b"ok\n", &big, b"yy\nnext\n"]);
        assert_eq!(out, vec!["ok".to_string(), format!("<too long {}>", MAX_LINE + 12), "next".into()]);
    }

    #[test]
    fn an_overlong_line_inside_one_chunk_is_cut_too() {
        let mut chunk = b"ok\n".to_vec();
        chunk.extend(std::iter::repeat_n(b'z', 5 * 1024));
        chunk.extend_from_slice(b"\nnext\n");
        assert_eq!(
            split(&[&chunk]),
            vec!["ok".to_string(), format!("<too long {}>", 5 * 1024), "next".into()]
        );
    }

    #[test]
    fn float_fields_are_checked() {
        let long = "9".repeat(5000) + "x";
        let e = float(Some(&long), "q").unwrap_err().to_string();
        assert!(e.len() < 200 && e.contains('…'), "{e}");
        assert_eq!(float(Some("1.5e3"), "q").unwrap(), 1500.0);
        assert!(float(Some("abc"), "q").unwrap_err().to_string().contains("`q` is `abc`"));
        assert!(float(Some("inf"), "q").is_err());
        assert!(float(None, "q").unwrap_err().to_string().contains("missing"));
    }
}
