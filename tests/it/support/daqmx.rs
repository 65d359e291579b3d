//! The NI-DAQmx stand-in (`tests/daqmx_stub/nidaqmx_stub.c`), compiled into
//! a shared library once per test run with the C compiler the `cc` crate
//! finds, and a writer of the feed files it plays.
//!
//! The library goes to Cargo's per-target temporary folder, named by a hash
//! of its source, so it is built once per change. Parallel tests never race:
//! within a process a `OnceLock` builds it once; across processes each
//! builds under its own temporary name and renames the file into place
//! (atomic), so a reader sees no file or a whole one.

#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const SOURCE: &str = include_str!("../../daqmx_stub/nidaqmx_stub.c");

/// The platform's host triple, for `cc` outside a build script.
fn triple() -> String {
    let arch = std::env::consts::ARCH;
    match std::env::consts::OS {
        "linux" => format!("{arch}-unknown-linux-gnu"),
        "macos" => format!("{arch}-apple-darwin"),
        "windows" => format!("{arch}-pc-windows-msvc"),
        os => format!("{arch}-unknown-{os}"),
    }
}

/// The stand-in library's path, building it on first use.
pub fn stub_lib() -> &'static Path {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("daqmx-stub");
        std::fs::create_dir_all(&dir).unwrap();
        let hash =
            SOURCE.bytes().fold(0xcbf29ce484222325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100000001b3));
        let name = if cfg!(windows) {
            format!("nidaqmx_stub_{hash:016x}.dll")
        } else {
            format!("libnidaqmx_stub_{hash:016x}.so")
        };
        let lib = dir.join(name);
        if lib.exists() {
            return lib;
        }
        let pid = std::process::id();
        let tmp = dir.join(format!("building-{pid}-{}", lib.file_name().unwrap().to_string_lossy()));
        let src_own = dir.join(format!("nidaqmx_stub_{hash:016x}_{pid}.c"));
        std::fs::write(&src_own, SOURCE).unwrap();
        let t = triple();
        let compiler = cc::Build::new()
            .target(&t)
            .host(&t)
            .opt_level(1)
            .cargo_metadata(false)
            .cargo_warnings(false)
            .get_compiler();
        let mut cmd = compiler.to_command();
        if compiler.is_like_msvc() {
            cmd.arg("/LD").arg(&src_own).arg(format!("/Fe{}", tmp.display()));
        } else {
            cmd.args(["-shared", "-fPIC", "-o"]).arg(&tmp).arg(&src_own).arg("-lm");
        }
        let out = cmd.output().expect("run the C compiler for the NI-DAQmx stand-in");
        assert!(
            out.status.success(),
            "building the NI-DAQmx stand-in failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::rename(&tmp, &lib).unwrap();
        let _ = std::fs::remove_file(&src_own);
        lib
    })
}

/// Write a feed: `width` channels per scan, scans from `scan(k, &mut buf)` for k < n.
pub fn write_feed(path: &Path, width: usize, n: u64, mut scan: impl FnMut(u64, &mut [f64])) {
    let f = std::fs::File::create(path).unwrap();
    let mut w = std::io::BufWriter::new(f);
    writeln!(w, "wtdaq-stub-feed/1 {width}").unwrap();
    let mut buf = vec![0.0; width];
    for k in 0..n {
        scan(k, &mut buf);
        for v in &buf {
            w.write_all(&v.to_le_bytes()).unwrap();
        }
    }
    w.flush().unwrap();
}
