//! The name of a run: [`RunId`], checked once where it enters wtdaq.
//!
//! A run's id is also the name of its folder (`runs/<campaign>/<run_id>/`),
//! of its archive partitions (`loadcell/run_id=<id>/`) and of its rows in
//! every table of results, so it must be a name any file system, shell and
//! URL takes as it is: letters, digits, `.`, `_` and `-`, at least one of
//! them, and not `.` or `..` (which name the campaign folder itself or its
//! parent rather than a run). The recorder, the LabVIEW importer and the
//! `run.toml` reader all parse their id through [`RunId`]'s `FromStr`, so
//! the rule is written once and an id in hand is known to be valid.

use std::borrow::Borrow;
use std::fmt;
use std::ops::Deref;
use std::path::Path;
use std::str::FromStr;

/// A valid run id: non-empty, letters, digits, `.`, `_` or `-`, neither `.` nor `..`.
///
/// Serialises as a plain string; deserialising checks the rule.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct RunId(String);

/// Why a string is not a [`RunId`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{found}` is not a valid run_id: expected {}", self.expected())]
pub struct RunIdError {
    /// The string refused.
    pub found: String,
    /// What is wrong with it.
    pub reason: RunIdFault,
}

/// What is wrong with a refused run id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunIdFault {
    /// It is empty.
    Empty,
    /// It holds a character other than a letter, a digit, `.`, `_` or `-`.
    Char(char),
    /// It is `.` or `..`, which name a folder or its parent, not a run.
    Dots,
}

impl RunIdError {
    /// What a run id must be, for messages that name the key or option themselves
    /// ("key `run_id` is `a b`, expected …").
    pub fn expected(&self) -> String {
        const RULE: &str = "letters, digits, `.`, `_` or `-`";
        match self.reason {
            RunIdFault::Empty => format!("a non-empty name of {RULE}"),
            RunIdFault::Char(c) => format!("{RULE} (found {c:?})"),
            RunIdFault::Dots => {
                format!("{RULE}, other than `.` and `..` (they name the campaign folder or its parent)")
            }
        }
    }
}

impl RunId {
    /// Check `s` against the rule.
    pub fn parse(s: &str) -> Result<RunId, RunIdError> {
        let fault = if s.is_empty() {
            Some(RunIdFault::Empty)
        } else if let Some(c) = s.chars().find(|c| !(c.is_ascii_alphanumeric() || "._-".contains(*c))) {
            Some(RunIdFault::Char(c))
        } else if s == "." || s == ".." {
            Some(RunIdFault::Dots)
        } else {
            None
        };
        match fault {
            Some(reason) => Err(RunIdError { found: s.to_owned(), reason }),
            None => Ok(RunId(s.to_owned())),
        }
    }

    /// The id as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The id as an owned string.
    pub fn into_string(self) -> String {
        self.0
    }
}

impl FromStr for RunId {
    type Err = RunIdError;
    fn from_str(s: &str) -> Result<RunId, RunIdError> {
        RunId::parse(s)
    }
}

impl TryFrom<&str> for RunId {
    type Error = RunIdError;
    fn try_from(s: &str) -> Result<RunId, RunIdError> {
        RunId::parse(s)
    }
}

impl TryFrom<String> for RunId {
    type Error = RunIdError;
    fn try_from(s: String) -> Result<RunId, RunIdError> {
        RunId::parse(&s)
    }
}

impl From<RunId> for String {
    fn from(id: RunId) -> String {
        id.0
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(&self.0)
    }
}

impl Deref for RunId {
    type Target = str;
    fn deref(&self) -> &str {
        &self.0
    }
}

impl AsRef<str> for RunId {
    fn as_ref(&self) -> &str {
        &self.0
    }
}

impl AsRef<Path> for RunId {
    fn as_ref(&self) -> &Path {
        Path::new(&self.0)
    }
}

impl Borrow<str> for RunId {
    fn borrow(&self) -> &str {
        &self.0
    }
}

impl PartialEq<str> for RunId {
    fn eq(&self, other: &str) -> bool {
        self.0 == other
    }
}

impl PartialEq<&str> for RunId {
    fn eq(&self, other: &&str) -> bool {
        self.0 == *other
    }
}

impl PartialEq<String> for RunId {
    fn eq(&self, other: &String) -> bool {
        &self.0 == other
    }
}

impl PartialEq<RunId> for String {
    fn eq(&self, other: &RunId) -> bool {
        *self == other.0
    }
}

impl PartialEq<RunId> for &str {
    fn eq(&self, other: &RunId) -> bool {
        *self == other.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_letters_digits_dot_underscore_dash() {
        for s in ["sphere-a0", "A", "0", "run_1.2", "-", "_", "...", ".hidden", "a..b", "x."] {
            let id: RunId = s.parse().unwrap_or_else(|e| panic!("{s:?}: {e}"));
            assert_eq!(id.as_str(), s);
            assert_eq!(id.to_string(), s);
            assert_eq!(&*id, s);
        }
        // Tables align run ids like any string.
        assert_eq!(
            format!("{:<6}|{:>4}", RunId::parse("ab").unwrap(), RunId::parse("c").unwrap()),
            "ab    |   c"
        );
    }

    #[test]
    fn refuses_what_would_not_name_one_run_folder() {
        let cases = [
            ("", RunIdFault::Empty),
            (".", RunIdFault::Dots),
            ("..", RunIdFault::Dots),
            ("a/b", RunIdFault::Char('/')),
            ("../x", RunIdFault::Char('/')),
            ("a b", RunIdFault::Char(' ')),
            ("a\tb", RunIdFault::Char('\t')),
            ("a\\b", RunIdFault::Char('\\')),
            ("sphère", RunIdFault::Char('è')),
            ("a=b", RunIdFault::Char('=')),
            ("\u{0}", RunIdFault::Char('\u{0}')),
        ];
        for (s, want) in cases {
            let e = RunId::parse(s).unwrap_err();
            assert_eq!(e.reason, want, "{s:?}");
            assert_eq!(e.found, s);
            assert!(RunId::try_from(s).is_err() && RunId::try_from(s.to_owned()).is_err(), "{s:?}");
        }
        let e = RunId::parse("a b").unwrap_err().to_string();
        assert_eq!(e, "`a b` is not a valid run_id: expected letters, digits, `.`, `_` or `-` (found ' ')");
        assert!(RunId::parse("..").unwrap_err().to_string().contains("other than `.` and `..`"));
        assert!(RunId::parse("").unwrap_err().to_string().contains("a non-empty name"));
    }

    #[test]
    fn serde_is_a_checked_string() {
        let id = RunId::parse("sting-a0").unwrap();
        assert_eq!(serde_json::to_string(&id).unwrap(), "\"sting-a0\"");
        let back: RunId = serde_json::from_str("\"sting-a0\"").unwrap();
        assert_eq!(back, id);
        let e = serde_json::from_str::<RunId>("\"..\"").unwrap_err().to_string();
        assert!(e.contains("not a valid run_id"), "{e}");
        assert!(serde_json::from_str::<RunId>("\"a/b\"").is_err());
    }

    #[test]
    fn compares_with_strings_both_ways() {
        let id = RunId::parse("kite").unwrap();
        let (s, owned): (&str, String) = ("kite", "kite".into());
        assert_eq!(id, s);
        assert_eq!(s, id);
        assert_eq!(id, *s);
        assert_eq!(id, owned);
        assert_eq!(owned, id);
        assert!(id != "kite2");
        assert_eq!(AsRef::<Path>::as_ref(&id), Path::new("kite"));
    }
}
