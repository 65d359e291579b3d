//! Recordings made by other tools, brought into wtdaq runs.
//!
//! Each format is an adapter: [`lvm`] reads LabVIEW Measurement files.

pub mod lvm;
