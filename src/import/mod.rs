//! Recordings from other tools, brought into wtdaq.
//!
//! Labs keep years of recordings in the formats their acquisition software
//! wrote. This layer reads them: [`tdms`] reads LabVIEW / NI-DAQmx TDMS
//! files (properties, channel list, and a streaming read of the channels'
//! values), for the importer that maps their channels onto a run's columns.

pub mod tdms;
