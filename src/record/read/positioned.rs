//! A Parquet file read by position: each range the decoder asks for is one
//! positioned read (`pread`), from one open file.
//!
//! Why: the parquet crate's own reader for a [`File`] clones the
//! descriptor, seeks and reads for every page it touches, twice a page (the
//! header through an 8 KiB buffer, then the data), and closes the clone:
//! eight system calls a page, about 31 000 for the bench campaign's
//! archive, and 4–5 % of the CPU time of reducing it. Here it is two
//! reads a page and nothing else; what is read is the same bytes.

use std::fs::File;
use std::io::{self, BufReader, Read};
use std::sync::Arc;

use bytes::Bytes;
use parquet::file::reader::{ChunkReader, Length};

/// Bytes read ahead for a page header (the header of a data page is a few
/// dozen bytes; a longer one is read on, as any reader is).
const HEADER_READ: usize = 1024;

/// An open file whose ranges are read by position.
pub(super) struct PositionedFile {
    file: Arc<File>,
    len: u64,
}

impl PositionedFile {
    pub(super) fn new(file: File) -> io::Result<PositionedFile> {
        let len = file.metadata()?.len();
        Ok(PositionedFile { file: Arc::new(file), len })
    }
}

/// A reader from a position of the file on, by positioned reads.
pub(super) struct At {
    file: Arc<File>,
    pos: u64,
}

impl Read for At {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = read_at(&self.file, buf, self.pos)?;
        self.pos += n as u64;
        Ok(n)
    }
}

#[cfg(unix)]
fn read_at(f: &File, buf: &mut [u8], pos: u64) -> io::Result<usize> {
    std::os::unix::fs::FileExt::read_at(f, buf, pos)
}

#[cfg(windows)]
fn read_at(f: &File, buf: &mut [u8], pos: u64) -> io::Result<usize> {
    std::os::windows::fs::FileExt::seek_read(f, buf, pos)
}

impl Length for PositionedFile {
    fn len(&self) -> u64 {
        self.len
    }
}

impl ChunkReader for PositionedFile {
    type T = BufReader<At>;

    fn get_read(&self, start: u64) -> parquet::errors::Result<Self::T> {
        Ok(BufReader::with_capacity(HEADER_READ, At { file: Arc::clone(&self.file), pos: start }))
    }

    fn get_bytes(&self, start: u64, length: usize) -> parquet::errors::Result<Bytes> {
        let mut buf = Vec::with_capacity(length);
        let read =
            At { file: Arc::clone(&self.file), pos: start }.take(length as u64).read_to_end(&mut buf)?;
        if read != length {
            return Err(parquet::errors::ParquetError::EOF(format!(
                "expected {length} bytes at offset {start}, the file ends after {read}"
            )));
        }
        Ok(buf.into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write as _;

    #[test]
    fn ranges_and_readers_give_the_files_bytes_and_a_short_range_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.bin");
        let data: Vec<u8> = (0..5000u32).map(|i| (i * 7 % 251) as u8).collect();
        File::create(&path).unwrap().write_all(&data).unwrap();
        let f = PositionedFile::new(File::open(&path).unwrap()).unwrap();
        assert_eq!(f.len(), 5000);
        assert_eq!(&f.get_bytes(100, 2000).unwrap()[..], &data[100..2100]);
        assert_eq!(&f.get_bytes(4999, 1).unwrap()[..], &data[4999..]);
        // Two readers at once do not move each other (each has its position).
        let (mut a, mut b) = (f.get_read(10).unwrap(), f.get_read(3000).unwrap());
        let (mut x, mut y) = (vec![0; 1500], vec![0; 1500]);
        a.read_exact(&mut x).unwrap();
        b.read_exact(&mut y).unwrap();
        assert_eq!((&x[..], &y[..]), (&data[10..1510], &data[3000..4500]));
        let mut rest = Vec::new();
        b.read_to_end(&mut rest).unwrap();
        assert_eq!(&rest[..], &data[4500..]);
        let e = f.get_bytes(4000, 2000).unwrap_err().to_string();
        assert!(e.contains("2000 bytes at offset 4000") && e.contains("after 1000"), "{e}");
    }
}
