//! Which channels of an LVM segment the map names.
//!
//! The map itself (columns, units, what a stream needs) is the import
//! core's; here, per segment, the channels are found (by name or `#k`),
//! unit labels that contradict their column are warned of, and channels
//! that do not share one time base are refused.

use super::{Cx, ImportError, ImportWarning};
use crate::import::lvm::SegmentHeader;

/// The channels of one segment that the map names.
pub(super) struct Mapped {
    /// The channel whose X is the time: the first mapped.
    pub time: usize,
    /// Every mapped channel, in map order.
    pub all: Vec<usize>,
}

/// The channels of segment `seg` (number `this`) that the map names, in map
/// order; warns of contradicting unit labels into `warnings`; refuses
/// channels whose `X0`/`Delta_X` differ (they cannot be rows of one stream).
pub(super) fn resolve(
    cx: &Cx,
    map: &[(String, String)],
    seg: &SegmentHeader,
    this: usize,
    warnings: &mut Vec<ImportWarning>,
) -> Result<Mapped, ImportError> {
    let mut chans = Vec::with_capacity(cx.opts.map.len());
    for (col, name) in map {
        let i = seg
            .find(name)
            .map_err(|m| cx.at(seg.line, format!("segment {this}: --map {col}={name}: {m}")))?;
        chans.push(i);
    }
    for ((col, _), &c) in map.iter().zip(&chans) {
        if let Some(label) = &seg.channels[c].unit
            && let Some(m) = crate::import::map::unit_mismatch(col, label)
        {
            warnings.push(ImportWarning::UnitLabel {
                file: cx.lvm.to_owned(),
                segment: this,
                channel: seg.channels[c].name.clone(),
                label: label.clone(),
                label_unit: m,
                column: col.clone(),
            });
        }
    }
    let Some((&tch, rest)) = chans.split_first() else {
        return Err(ImportError::Usage("no COLUMN=CHANNEL mappings".into()));
    };
    for &c in rest {
        let (a, b) = (&seg.channels[tch], &seg.channels[c]);
        if a.dx.zip(b.dx).is_some_and(|(p, q)| (p - q).abs() > 1e-12 * p.abs().max(q.abs()))
            || a.x0.zip(b.x0).is_some_and(|(p, q)| (p - q).abs() > 1e-9 * p.abs().max(q.abs()).max(1.0))
        {
            return Err(cx.at(
                seg.line,
                format!(
                    "segment {this}: channels `{}` and `{}` have different X0/Delta_X; they cannot be rows of one stream",
                    a.name, b.name
                ),
            ));
        }
    }
    Ok(Mapped { time: tch, all: chans })
}
