//! The instruments' wire protocols, written once (docs/contracts.md §2).
//!
//! Each protocol's constants, encoders and decoders live here and nowhere
//! else. The acquisition daemon ([`crate::acquire`]) decodes what the
//! instruments send and encodes what it asks of them; the simulator
//! ([`crate::sim`]) does the opposite with the same functions, so a change
//! to a format is made in one place and both ends follow it.
//!
//! | file | protocol |
//! |---|---|
//! | [`netft`] | ATI Net F/T / Axia: RDT requests and records over UDP, READCALINFO over TCP (§2.1) |
//! | [`ati_ascii`] | the ATI controller's serial `QS` lines (§2.2) |
//! | [`gauge`] | raw gauge volts: `gauge-text` lines, `gauge-frames` with CRC (§2.3) |
//! | [`tunnel_text`] | the tunnel's lines with `*HH` checksums (§2.4) |
//! | [`lines`] | bounded line splitting and field parsing for the text formats |
//!
//! Everything here is pure: no sockets, no clocks, no files. The codecs'
//! malformed-input behaviour is unit-tested in each file and fuzzed in
//! `tests/fuzz.rs`; the expected bytes of those tests are built by hand from
//! docs/contracts.md, never with the encoder under test.

pub mod ati_ascii;
pub mod gauge;
pub mod lines;
pub mod netft;
pub mod tunnel_text;
