//! SHA-256 digests as lowercase hex, the one form wtdaq writes them in.
//!
//! A run's `run.toml` records the hash of the `.cal` file it was recorded
//! with, and a report's provenance lists every input with its hash, so that
//! a result can be traced to the exact bytes it came from. Files are hashed
//! in 64 KiB reads, so a multi-gigabyte run costs no memory.

use sha2::{Digest, Sha256};
use std::path::Path;

/// The SHA-256 of `bytes`, 64 lowercase hex digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// A file that could not be hashed: which file, which step, and (as its
/// source) what the system said.
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot {step}", path.display())]
pub struct HashError {
    /// The file.
    pub path: std::path::PathBuf,
    /// `open` or `read`.
    pub step: &'static str,
    /// The I/O error.
    pub source: std::io::Error,
}

/// The SHA-256 of the file at `path` and its length in bytes.
pub fn sha256_file(path: &Path) -> Result<(String, u64), HashError> {
    let fail = |step| move |source| HashError { path: path.to_owned(), step, source };
    let mut f = std::fs::File::open(path).map_err(fail("open"))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut bytes = 0u64;
    loop {
        let n = std::io::Read::read(&mut f, &mut buf).map_err(fail("read"))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
        bytes += n as u64;
    }
    Ok((hex(&h.finalize()), bytes))
}

fn hex(digest: &[u8]) -> String {
    use std::fmt::Write;
    digest.iter().fold(String::with_capacity(64), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_digests() {
        // FIPS 180-2, appendix B.1, and the empty message.
        assert_eq!(sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
        assert_eq!(sha256_hex(b""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    }

    #[test]
    fn a_file_hashes_like_its_bytes_across_read_boundaries() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.bin");
        let data: Vec<u8> = (0..200_000u32).map(|i| (i * 7 % 251) as u8).collect();
        std::fs::write(&p, &data).unwrap();
        assert_eq!(sha256_file(&p).unwrap(), (sha256_hex(&data), data.len() as u64));
        let err = sha256_file(&dir.path().join("missing")).unwrap_err();
        assert!(err.to_string().ends_with("missing: cannot open") && err.step == "open", "{err}");
    }
}
