//! The integration tests, in one binary (as ripgrep keeps one): one module a
//! topic, and [`support`] for what several topics share (the physics-based
//! campaign synthesiser, running the `wtdaq` binary, the live console's HTTP,
//! the acquisition loopback peers). One binary links once and runs every
//! topic's tests in one pool of threads.
//!
//! `cargo test --test it TOPIC::` runs one topic (for example
//! `cargo test --test it e2e:: -- --nocapture`). The browser test of the live
//! console stays a binary of its own (`tests/live_browser.rs`): it needs
//! Chromium and CI runs it alone with `--ignored`.

mod support;

mod acquire_addresses;
mod acquire_faults;
mod acquire_loopback;
mod acquire_nonfinite;
mod acquire_process;
mod acquire_signals;
mod acquire_start;
mod archive;
mod calibration;
mod cli_args;
mod cli_output;
mod compare;
mod daqmx;
mod demo;
mod e2e;
mod examples;
mod fuzz;
mod hostile;
mod import_csv;
mod live;
mod lvm;
mod lvm_checks;
mod operator;
mod plan;
mod read_paths;
mod reduce;
mod report;
mod report_typeset;
mod robust_reduce;
mod sim;
mod sim_reduce;
mod tdms;
