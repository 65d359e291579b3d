//! The command line's one output path.
//!
//! Rust ignores SIGPIPE, so a write to a pipe whose reader has gone fails
//! with `BrokenPipe`, and `println!` turns that failure into a panic (exit
//! 101). Every subcommand writes through this module instead:
//!
//! - [`outln!`] writes a line of results to stdout. If the reader has gone
//!   (`wtdaq cal show FILE | head -n 3`) it returns [`OutputClosed`]; `main`
//!   then ends quietly with exit status 0, as the reader asked for no more.
//!   Any other write error (a full disk, say) is an error that says so.
//! - [`errln!`] writes a warning or status line to stderr and never fails:
//!   a line nobody can read is dropped, and the work goes on. A recording
//!   never stops because its terminal went away.
//!
//! [`guard_std_fds`] runs first: a standard descriptor that was closed
//! (`wtdaq acquire … >&-`) is pointed at `/dev/null`, so no file the
//! subcommand opens can take its number and receive its printout.

use std::fmt;
use std::io::Write;

/// Standard output was closed by its reader; nothing more can be shown.
#[derive(Debug)]
pub struct OutputClosed;

impl fmt::Display for OutputClosed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("standard output was closed by its reader")
    }
}

impl std::error::Error for OutputClosed {}

/// Write one line to stdout (see the module notes).
pub fn stdout_line(args: fmt::Arguments<'_>) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    let r = out.write_fmt(args).and_then(|()| out.write_all(b"\n")).and_then(|()| out.flush());
    match r {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(OutputClosed.into()),
        Err(e) => Err(anyhow::anyhow!("cannot write to standard output: {e}")),
    }
}

/// Write text as it is (it ends its own lines) to stdout.
pub fn stdout_text(args: fmt::Arguments<'_>) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_fmt(args).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(OutputClosed.into()),
        Err(e) => Err(anyhow::anyhow!("cannot write to standard output: {e}")),
    }
}

/// Write one line to stderr; a failure is ignored (see the module notes).
pub fn stderr_line(args: fmt::Arguments<'_>) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(args).and_then(|()| err.write_all(b"\n"));
}

/// Whether an error is only that stdout's reader went away.
pub fn is_output_closed(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.is::<OutputClosed>()
            || c.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Point closed standard descriptors (0, 1, 2) at `/dev/null`.
pub fn guard_std_fds() {
    #[cfg(unix)]
    for fd in 0..3 {
        // SAFETY: fcntl(F_GETFD) only queries the descriptor; open and dup2
        // act on descriptors this process owns, before any thread starts.
        unsafe {
            if libc::fcntl(fd, libc::F_GETFD) == -1 {
                let null = libc::open(c"/dev/null".as_ptr(), libc::O_RDWR);
                if null >= 0 && null != fd {
                    libc::dup2(null, fd);
                    libc::close(null);
                }
            }
        }
    }
}

/// `outln!(…)`: a line of results on stdout; `?`s [`OutputClosed`] out of the caller.
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::cli::out::stdout_line(format_args!($($arg)*))?
    };
}

/// `out!(…)`: text that ends its own lines on stdout, like [`outln!`].
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::out::stdout_text(format_args!($($arg)*))?
    };
}

/// `errln!(…)`: a warning or status line on stderr, dropped if nobody reads it.
macro_rules! errln {
    ($($arg:tt)*) => {
        $crate::cli::out::stderr_line(format_args!($($arg)*))
    };
}

pub(crate) use {errln, out, outln};
