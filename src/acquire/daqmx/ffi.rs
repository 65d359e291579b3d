//! NI-DAQmx, loaded at run time: the eleven C functions wtdaq calls.
//!
//! wtdaq never links against NI-DAQmx. The library is opened with
//! `libloading` when a `daqmx:` address is used, from the file that
//! `WTDAQ_NIDAQMX_LIB` names, else from the platform's name for it
//! (`libnidaqmx.so` on Linux, `nicaiu.dll` on Windows), so wtdaq builds,
//! tests and runs every other source on a machine without NI software, and
//! a stand-in library that provides the same eleven symbols can take its
//! place (the tests build one).
//!
//! The signatures are those of NI's `NIDAQmx.h`: `TaskHandle` is a pointer,
//! `int32` a 32-bit signed integer (the header's `signed long` is 32 bits on
//! Windows, and its LP64 branch uses `int` on Linux), `uInt32`, `uInt64`,
//! `float64` and `bool32` (an `uInt32`) as there. The header declares them
//! `__stdcall` on Windows and plain C elsewhere: `extern "system"` is both.
//!
//! [`Task`] wraps a task handle: every call returns NI's status code
//! ([`Status`]); the handle is cleared when the task is dropped.

use std::ffi::{CStr, CString, c_char, c_void};
use std::path::PathBuf;
use std::sync::Arc;

/// `TaskHandle`: an opaque pointer.
type TaskHandle = *mut c_void;

/// `DAQmx_Val_ContSamps`: continuous sampling.
pub(crate) const VAL_CONT_SAMPS: i32 = 10123;
/// `DAQmx_Val_Rising`: sample on the rising edge of the clock.
pub(crate) const VAL_RISING: i32 = 10280;
/// `DAQmx_Val_Volts`.
pub(crate) const VAL_VOLTS: i32 = 10348;
/// `DAQmx_Val_GroupByScanNumber`: interleaved samples.
pub(crate) const VAL_GROUP_BY_SCAN_NUMBER: u32 = 1;
/// `DAQmx_Val_Diff`.
pub(crate) const VAL_DIFF: i32 = 10106;
/// `DAQmx_Val_RSE`.
pub(crate) const VAL_RSE: i32 = 10083;
/// `DAQmx_Val_NRSE`.
pub(crate) const VAL_NRSE: i32 = 10078;
/// `DAQmx_Val_PseudoDiff`.
pub(crate) const VAL_PSEUDO_DIFF: i32 = 12529;
/// `DAQmxErrorSamplesNoLongerAvailable`: the input buffer overflowed.
pub(crate) const ERR_OVERFLOW: i32 = -200279;
/// `DAQmxErrorSamplesNotYetAvailable`: a read timed out.
pub(crate) const ERR_TIMEOUT: i32 = -200284;

/// The environment variable that names the library file.
pub(crate) const LIB_ENV: &str = "WTDAQ_NIDAQMX_LIB";

/// The platform's name for the NI-DAQmx C library.
pub(crate) const DEFAULT_LIB: &str = if cfg!(windows) { "nicaiu.dll" } else { "libnidaqmx.so" };

/// The library could not be opened or lacks a function.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be opened.
    #[error(
        "cannot load the NI-DAQmx library `{lib}` ({source}): install NI-DAQmx (the driver from \
         ni.com, with its C API: `libnidaqmx.so` on Linux, `nicaiu.dll` on Windows), or name the \
         library file in WTDAQ_NIDAQMX_LIB"
    )]
    Open {
        /// The file tried.
        lib: String,
        /// The loader's reason.
        source: libloading::Error,
    },
    /// The library has no such function.
    #[error("the NI-DAQmx library `{lib}` has no function `{symbol}` ({source}); is it NI-DAQmx?")]
    Symbol {
        /// The file.
        lib: String,
        /// The missing function.
        symbol: &'static str,
        /// The loader's reason.
        source: libloading::Error,
    },
}

type CreateTask = unsafe extern "system" fn(*const c_char, *mut TaskHandle) -> i32;
type CreateAiVoltageChan = unsafe extern "system" fn(
    TaskHandle,
    *const c_char,
    *const c_char,
    i32,
    f64,
    f64,
    i32,
    *const c_char,
) -> i32;
type CfgSampClkTiming = unsafe extern "system" fn(TaskHandle, *const c_char, f64, i32, i32, u64) -> i32;
type CfgInputBuffer = unsafe extern "system" fn(TaskHandle, u32) -> i32;
type GetSampClkRate = unsafe extern "system" fn(TaskHandle, *mut f64) -> i32;
type TaskFn = unsafe extern "system" fn(TaskHandle) -> i32;
type ReadAnalogF64 =
    unsafe extern "system" fn(TaskHandle, i32, f64, u32, *mut f64, u32, *mut i32, *mut u32) -> i32;
type GetExtendedErrorInfo = unsafe extern "system" fn(*mut c_char, u32) -> i32;
type GetErrorString = unsafe extern "system" fn(i32, *mut c_char, u32) -> i32;

/// The loaded library and its eleven functions.
pub(crate) struct Api {
    create_task: CreateTask,
    create_ai_voltage_chan: CreateAiVoltageChan,
    cfg_samp_clk_timing: CfgSampClkTiming,
    cfg_input_buffer: CfgInputBuffer,
    get_samp_clk_rate: GetSampClkRate,
    start_task: TaskFn,
    read_analog_f64: ReadAnalogF64,
    stop_task: TaskFn,
    clear_task: TaskFn,
    get_extended_error_info: GetExtendedErrorInfo,
    get_error_string: GetErrorString,
    /// Where it was loaded from, for messages and run.toml.
    pub(crate) path: String,
    // Kept last: the function pointers above are valid while it is loaded.
    _lib: libloading::Library,
}

impl std::fmt::Debug for Api {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Api").field("path", &self.path).finish_non_exhaustive()
    }
}

/// The library file to load: `WTDAQ_NIDAQMX_LIB`, else the platform's name.
pub(crate) fn library_path() -> PathBuf {
    std::env::var_os(LIB_ENV)
        .filter(|v| !v.is_empty())
        .map_or_else(|| PathBuf::from(DEFAULT_LIB), PathBuf::from)
}

impl Api {
    /// Open the library and look up the eleven functions.
    pub(crate) fn load() -> Result<Arc<Api>, LoadError> {
        let path = library_path();
        let lib_name = path.display().to_string();
        // SAFETY: loading a library runs its initialisers; that is what
        // using NI-DAQmx (or a stand-in named by the user) means.
        let lib = unsafe { libloading::Library::new(&path) }
            .map_err(|source| LoadError::Open { lib: lib_name.clone(), source })?;
        macro_rules! sym {
            ($name:literal) => {{
                // SAFETY: the type is the function's signature in NIDAQmx.h.
                let s = unsafe { lib.get(concat!($name, "\0").as_bytes()) }
                    .map_err(|source| LoadError::Symbol { lib: lib_name.clone(), symbol: $name, source })?;
                *s
            }};
        }
        Ok(Arc::new(Api {
            create_task: sym!("DAQmxCreateTask"),
            create_ai_voltage_chan: sym!("DAQmxCreateAIVoltageChan"),
            cfg_samp_clk_timing: sym!("DAQmxCfgSampClkTiming"),
            cfg_input_buffer: sym!("DAQmxCfgInputBuffer"),
            get_samp_clk_rate: sym!("DAQmxGetSampClkRate"),
            start_task: sym!("DAQmxStartTask"),
            read_analog_f64: sym!("DAQmxReadAnalogF64"),
            stop_task: sym!("DAQmxStopTask"),
            clear_task: sym!("DAQmxClearTask"),
            get_extended_error_info: sym!("DAQmxGetExtendedErrorInfo"),
            get_error_string: sym!("DAQmxGetErrorString"),
            path: lib_name,
            _lib: lib,
        }))
    }

    /// NI's extended text for the last error of this thread.
    pub(crate) fn extended_error(&self) -> String {
        let mut buf = vec![0 as c_char; 2048];
        // SAFETY: the buffer holds as many bytes as we say.
        unsafe { (self.get_extended_error_info)(buf.as_mut_ptr(), buf.len() as u32) };
        text_of(&buf)
    }

    /// NI's short text for a status code.
    pub(crate) fn error_string(&self, code: i32) -> String {
        let mut buf = vec![0 as c_char; 512];
        // SAFETY: as above.
        unsafe { (self.get_error_string)(code, buf.as_mut_ptr(), buf.len() as u32) };
        text_of(&buf)
    }
}

/// A NUL-terminated C buffer as text (the last byte forced to NUL).
fn text_of(buf: &[c_char]) -> String {
    let mut b: Vec<u8> = buf.iter().map(|&c| c as u8).collect();
    if let Some(last) = b.last_mut() {
        *last = 0;
    }
    CStr::from_bytes_until_nul(&b).map(|s| s.to_string_lossy().trim().to_owned()).unwrap_or_default()
}

/// A failed call: NI's code, the function and NI's extended message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("NI-DAQmx {function} returned {code}: {message}")]
pub struct DaqmxError {
    /// NI's status code (negative).
    pub code: i32,
    /// The function that returned it.
    pub function: &'static str,
    /// `DAQmxGetExtendedErrorInfo`'s text.
    pub message: String,
}

/// One analog-input task.
pub(crate) struct Task {
    api: Arc<Api>,
    handle: TaskHandle,
}

// SAFETY: an NI-DAQmx task handle may be used from any thread (one at a
// time: a Task is owned by the one thread that reads it).
unsafe impl Send for Task {}

fn cstr(s: &str) -> CString {
    CString::new(s.replace('\0', "")).unwrap_or_default()
}

impl Task {
    /// `DAQmxCreateTask` with no name.
    pub(crate) fn create(api: &Arc<Api>) -> Result<Task, DaqmxError> {
        let mut handle: TaskHandle = std::ptr::null_mut();
        let name = cstr("");
        // SAFETY: a valid string and a pointer to a handle.
        let code = unsafe { (api.create_task)(name.as_ptr(), &mut handle) };
        let task = Task { api: api.clone(), handle };
        task.check("DAQmxCreateTask", code)?;
        Ok(task)
    }

    /// A negative code as an error with NI's text; `Ok(code)` otherwise (0 or a warning).
    fn check(&self, function: &'static str, code: i32) -> Result<i32, DaqmxError> {
        if code < 0 {
            let mut message = self.api.extended_error();
            if message.is_empty() {
                message = self.api.error_string(code);
            }
            return Err(DaqmxError { code, function, message });
        }
        Ok(code)
    }

    /// `DAQmxCreateAIVoltageChan(physical, "", terminal, min, max, DAQmx_Val_Volts, NULL)`.
    pub(crate) fn add_voltage_channels(
        &self,
        physical: &str,
        terminal: i32,
        range_v: f64,
    ) -> Result<i32, DaqmxError> {
        let (p, n) = (cstr(physical), cstr(""));
        // SAFETY: valid strings; a null custom scale is allowed by NI.
        let code = unsafe {
            (self.api.create_ai_voltage_chan)(
                self.handle,
                p.as_ptr(),
                n.as_ptr(),
                terminal,
                -range_v,
                range_v,
                VAL_VOLTS,
                std::ptr::null(),
            )
        };
        self.check("DAQmxCreateAIVoltageChan", code)
    }

    /// `DAQmxCfgSampClkTiming("", rate, rising, continuous, buffer)`: the onboard clock.
    pub(crate) fn timing(&self, rate_hz: f64, samps_per_chan: u64) -> Result<i32, DaqmxError> {
        let src = cstr("");
        // SAFETY: a valid string.
        let code = unsafe {
            (self.api.cfg_samp_clk_timing)(
                self.handle,
                src.as_ptr(),
                rate_hz,
                VAL_RISING,
                VAL_CONT_SAMPS,
                samps_per_chan,
            )
        };
        self.check("DAQmxCfgSampClkTiming", code)
    }

    /// `DAQmxCfgInputBuffer`: samples per channel the host buffer holds.
    pub(crate) fn input_buffer(&self, samps_per_chan: u32) -> Result<i32, DaqmxError> {
        // SAFETY: a plain call on our handle.
        let code = unsafe { (self.api.cfg_input_buffer)(self.handle, samps_per_chan) };
        self.check("DAQmxCfgInputBuffer", code)
    }

    /// `DAQmxGetSampClkRate`: the rate the device really runs at.
    pub(crate) fn clock_rate(&self) -> Result<f64, DaqmxError> {
        let mut hz = 0.0;
        // SAFETY: a pointer to a float64.
        let code = unsafe { (self.api.get_samp_clk_rate)(self.handle, &mut hz) };
        self.check("DAQmxGetSampClkRate", code)?;
        Ok(hz)
    }

    /// `DAQmxStartTask`.
    pub(crate) fn start(&self) -> Result<i32, DaqmxError> {
        // SAFETY: a plain call on our handle.
        let code = unsafe { (self.api.start_task)(self.handle) };
        self.check("DAQmxStartTask", code)
    }

    /// `DAQmxReadAnalogF64(samps_per_chan, timeout, GroupByScanNumber, buf)`:
    /// the status code and the samples per channel read (which the
    /// function reports also when it times out).
    pub(crate) fn read(&self, samps_per_chan: usize, timeout_s: f64, buf: &mut [f64]) -> (i32, usize) {
        let mut read: i32 = 0;
        // SAFETY: `buf` holds `buf.len()` float64; the reserved pointer is null as NI asks.
        let code = unsafe {
            (self.api.read_analog_f64)(
                self.handle,
                samps_per_chan as i32,
                timeout_s,
                VAL_GROUP_BY_SCAN_NUMBER,
                buf.as_mut_ptr(),
                buf.len() as u32,
                &mut read,
                std::ptr::null_mut(),
            )
        };
        (code, read.max(0) as usize)
    }

    /// The error of a read's negative status code, with NI's text.
    pub(crate) fn read_error(&self, code: i32) -> DaqmxError {
        self.check("DAQmxReadAnalogF64", code).err().unwrap_or(DaqmxError {
            code,
            function: "DAQmxReadAnalogF64",
            message: String::new(),
        })
    }

    /// NI's text for a (warning) code.
    pub(crate) fn describe(&self, code: i32) -> String {
        self.api.error_string(code)
    }
}

impl Drop for Task {
    fn drop(&mut self) {
        // SAFETY: the handle is ours and used no more.
        unsafe {
            (self.api.stop_task)(self.handle);
            (self.api.clear_task)(self.handle);
        }
    }
}
