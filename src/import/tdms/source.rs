//! Where the bytes come from: an open file, or bytes already in memory.
//!
//! The reader only ever asks for "these bytes at this offset", so the same
//! code reads a several-GB file without loading it and a test's bytes
//! without writing them to disk.

use std::fs::File;
use std::io;

/// The bytes of a TDMS file.
#[derive(Debug)]
pub(crate) enum Source {
    File { file: File, len: u64 },
    Bytes(Vec<u8>),
}

impl Source {
    pub(crate) fn len(&self) -> u64 {
        match self {
            Source::File { len, .. } => *len,
            Source::Bytes(b) => b.len() as u64,
        }
    }

    /// Fills `buf` from `offset`; an error if the source ends first.
    pub(crate) fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        match self {
            Source::File { file, .. } => read_file_at(file, offset, buf),
            Source::Bytes(b) => {
                let start = usize::try_from(offset).ok().filter(|s| *s <= b.len());
                match start.and_then(|s| b.get(s..s.checked_add(buf.len())?)) {
                    Some(s) => {
                        buf.copy_from_slice(s);
                        Ok(())
                    }
                    None => {
                        Err(io::Error::new(io::ErrorKind::UnexpectedEof, "read past the end of the data"))
                    }
                }
            }
        }
    }
}

#[cfg(unix)]
fn read_file_at(file: &File, offset: u64, buf: &mut [u8]) -> io::Result<()> {
    std::os::unix::fs::FileExt::read_exact_at(file, buf, offset)
}

#[cfg(windows)]
fn read_file_at(file: &File, mut offset: u64, mut buf: &mut [u8]) -> io::Result<()> {
    use std::os::windows::fs::FileExt;
    while !buf.is_empty() {
        match file.seek_read(buf, offset) {
            Ok(0) => {
                return Err(io::Error::new(io::ErrorKind::UnexpectedEof, "read past the end of the file"));
            }
            Ok(n) => {
                buf = &mut buf[n..];
                offset += n as u64;
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}
