//! Putting a stream's samples back in order by their device sequence number.
//!
//! Instruments number their samples; the network does not always deliver
//! them in that order or only once. [`Unwrap32`] turns a 32-bit counter that
//! wraps (Net F/T `ft_sequence`, the gauge frames' `u32`) into a 64-bit one
//! by comparing each value with the newest seen modulo 2³² (wrap-safe: a
//! difference below 2³¹ is forward). [`Sequencer`] then releases samples
//! strictly in order: a record that arrives early waits in a window of
//! `window` slots (at least 64) for the ones before it; a hole
//! that the window outruns is declared lost (a gap, never a silent shift in
//! time); a record equal to or older than one already released is dropped
//! and counted as a duplicate (or too-late reorder).

use std::collections::VecDeque;

/// Wrap-safe unwrapping of a 32-bit sequence counter into 64 bits.
#[derive(Debug, Clone, Default)]
pub(super) struct Unwrap32 {
    last: Option<u64>,
}

impl Unwrap32 {
    /// A fresh unwrapper (the first value is taken as is).
    pub(super) fn new() -> Unwrap32 {
        Unwrap32 { last: None }
    }

    /// The 64-bit value of `v`: the one nearest the newest value seen so far
    /// (forward by less than 2³¹, or backward by at most 2³¹).
    pub(super) fn unwrap(&mut self, v: u32) -> u64 {
        let Some(last) = self.last else {
            self.last = Some(v as u64);
            return v as u64;
        };
        let diff = v.wrapping_sub(last as u32) as i32 as i64;
        let full = (last as i64 + diff).max(0) as u64;
        if full > last {
            self.last = Some(full);
        }
        full
    }
}

/// What the sequencer did besides releasing samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SeqNote {
    /// `lost` samples starting at `from` never arrived.
    Gap {
        /// First missing sequence number.
        from: u64,
        /// How many are missing.
        lost: u64,
    },
    /// A sample with this number was already released or is already waiting.
    Duplicate(u64),
}

/// Releases samples in sequence order through a bounded reorder window.
#[derive(Debug)]
pub(super) struct Sequencer<T> {
    window: usize,
    /// Whether the first sample has been seen (it sets `next`).
    started: bool,
    /// The next sequence number to release (meaningful once started).
    next: u64,
    /// Slot `i` holds the sample numbered `next + i`, if it has arrived.
    pending: VecDeque<Option<T>>,
    waiting: usize,
}

impl<T> Sequencer<T> {
    /// A sequencer whose reorder window holds `window` samples (at least 64).
    pub(super) fn new(window: usize) -> Sequencer<T> {
        let window = window.max(64);
        Sequencer { window, started: false, next: 0, pending: VecDeque::with_capacity(window), waiting: 0 }
    }

    /// Samples waiting for an earlier one.
    pub(super) fn waiting(&self) -> usize {
        self.waiting
    }

    /// Offer a sample; in-order samples go to `out` as `(seq, sample)`,
    /// gaps and duplicates to `notes`.
    pub(super) fn push(
        &mut self,
        seq: u64,
        item: T,
        out: &mut impl FnMut(u64, T),
        notes: &mut impl FnMut(SeqNote),
    ) {
        if !self.started {
            (self.started, self.next) = (true, seq);
        }
        let next = self.next;
        if seq < next {
            notes(SeqNote::Duplicate(seq));
            return;
        }
        let mut off = (seq - next) as usize;
        if off == 0 && self.pending.is_empty() {
            // The common case: exactly the next one, nothing waiting.
            self.next = seq + 1;
            out(seq, item);
            return;
        }
        if off >= self.window {
            // The window cannot hold it: give up on the holes that keep it out.
            self.make_room(seq, out, notes);
            off = (seq - self.next) as usize;
        }
        while self.pending.len() <= off {
            self.pending.push_back(None);
        }
        if self.pending[off].is_some() {
            notes(SeqNote::Duplicate(seq));
            return;
        }
        self.pending[off] = Some(item);
        self.waiting += 1;
        self.release(out);
    }

    /// Release everything in order from the front while it is present.
    fn release(&mut self, out: &mut impl FnMut(u64, T)) {
        while let Some(slot) = self.pending.front_mut() {
            let Some(item) = slot.take() else { break };
            self.pending.pop_front();
            let seq = self.next;
            self.next = seq + 1;
            self.waiting -= 1;
            out(seq, item);
        }
    }

    /// Declare lost the holes at the front until `seq` fits in the window,
    /// releasing what is present on the way; a run of holes is declared
    /// lost whole (up to the next sample present, or to `seq`).
    fn make_room(&mut self, seq: u64, out: &mut impl FnMut(u64, T), notes: &mut impl FnMut(SeqNote)) {
        let mut hole_from: Option<u64> = None;
        loop {
            let next = self.next;
            let must = seq - next >= self.window as u64;
            let in_hole = hole_from.is_some();
            match self.pending.front() {
                Some(Some(_)) if must => {
                    if let Some(from) = hole_from.take() {
                        notes(SeqNote::Gap { from, lost: next - from });
                    }
                    if let Some(Some(item)) = self.pending.pop_front() {
                        self.waiting -= 1;
                        self.next = next + 1;
                        out(next, item);
                    }
                }
                Some(None) if must || in_hole => {
                    self.pending.pop_front();
                    hole_from.get_or_insert(next);
                    self.next = next + 1;
                }
                None if must || in_hole => {
                    hole_from.get_or_insert(next);
                    self.next = seq;
                    break;
                }
                _ => break,
            }
        }
        if let Some(from) = hole_from {
            notes(SeqNote::Gap { from, lost: self.next - from });
        }
        self.release(out);
    }

    /// Release everything waiting, declaring the holes between lost (end of
    /// stream, shutdown, a stall).
    pub(super) fn flush(&mut self, out: &mut impl FnMut(u64, T), notes: &mut impl FnMut(SeqNote)) {
        while self.waiting > 0 {
            let mut holes = 0u64;
            while let Some(None) = self.pending.front() {
                self.pending.pop_front();
                holes += 1;
            }
            if holes > 0 {
                let from = self.next;
                notes(SeqNote::Gap { from, lost: holes });
                self.next = from + holes;
            }
            self.release(out);
        }
        self.pending.clear();
    }

    /// Forget everything (after a reconnect, the device may count afresh).
    /// Call [`Sequencer::flush`] first to keep what is waiting.
    pub(super) fn reset(&mut self) {
        (self.started, self.next) = (false, 0);
        self.pending.clear();
        self.waiting = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(window: usize, input: &[u64]) -> (Vec<u64>, Vec<SeqNote>) {
        let mut s = Sequencer::new(window);
        let mut out = Vec::new();
        let mut notes = Vec::new();
        for &q in input {
            s.push(
                q,
                q,
                &mut |k, v| {
                    assert_eq!(k, v);
                    out.push(k)
                },
                &mut |n| notes.push(n),
            );
        }
        s.flush(&mut |k, _| out.push(k), &mut |n| notes.push(n));
        (out, notes)
    }

    #[test]
    fn unwrap32_crosses_the_wrap_both_ways() {
        let mut u = Unwrap32::new();
        assert_eq!(u.unwrap(u32::MAX - 1), (u32::MAX - 1) as u64);
        assert_eq!(u.unwrap(u32::MAX), u32::MAX as u64);
        assert_eq!(u.unwrap(0), 1u64 << 32);
        assert_eq!(u.unwrap(5), (1u64 << 32) + 5);
        // A late record from before the wrap stays before it.
        assert_eq!(u.unwrap(u32::MAX - 3), (u32::MAX - 3) as u64);
        assert_eq!(u.unwrap(6), (1u64 << 32) + 6);
    }

    #[test]
    fn in_order_passes_straight_through() {
        let (out, notes) = run(64, &[10, 11, 12, 13]);
        assert_eq!(out, vec![10, 11, 12, 13]);
        assert!(notes.is_empty());
    }

    #[test]
    fn reorders_within_the_window_and_drops_duplicates() {
        let (out, notes) = run(64, &[0, 2, 1, 3, 3, 1, 5, 4, 6]);
        assert_eq!(out, vec![0, 1, 2, 3, 4, 5, 6]);
        assert_eq!(notes, vec![SeqNote::Duplicate(3), SeqNote::Duplicate(1)]);
        // A record 63 places late is still put back.
        let late: Vec<u64> = vec![0].into_iter().chain(2..=64).chain([1]).collect();
        let (out, notes) = run(64, &late);
        assert_eq!(out, (0..=64).collect::<Vec<_>>());
        assert!(notes.is_empty(), "{notes:?}");
    }

    #[test]
    fn a_hole_the_window_outruns_is_one_gap() {
        // 5..=9 never arrive; 200 records later they are declared lost once.
        let input: Vec<u64> = (0..5).chain(10..300).collect();
        let (out, notes) = run(64, &input);
        assert_eq!(out, input);
        assert_eq!(notes, vec![SeqNote::Gap { from: 5, lost: 5 }]);
        // A big jump with nothing waiting.
        let (out, notes) = run(64, &[0, 1, 1000, 1001]);
        assert_eq!(out, vec![0, 1, 1000, 1001]);
        assert_eq!(notes, vec![SeqNote::Gap { from: 2, lost: 998 }]);
    }

    #[test]
    fn flush_releases_with_gaps() {
        let (out, notes) = run(64, &[0, 3, 4, 7]);
        assert_eq!(out, vec![0, 3, 4, 7]);
        assert_eq!(notes, vec![SeqNote::Gap { from: 1, lost: 2 }, SeqNote::Gap { from: 5, lost: 2 }]);
    }

    #[test]
    fn shuffled_lossy_stream_recovers_exactly() {
        // Deterministic shuffle within blocks of 32, a few losses and duplicates.
        let mut input = Vec::new();
        let lost = [77u64, 78, 500, 999];
        for block in 0..40u64 {
            let mut b: Vec<u64> = (block * 32..block * 32 + 32).filter(|q| !lost.contains(q)).collect();
            let n = b.len();
            for i in 0..n {
                b.swap(i, (i * 7 + block as usize) % n);
            }
            if block % 5 == 0 {
                b.push(block * 32 + 3);
            }
            input.extend(b);
        }
        let (out, notes) = run(64, &input);
        let want: Vec<u64> = (0..1280).filter(|q| !lost.contains(q)).collect();
        assert_eq!(out, want);
        let gaps: u64 = notes.iter().map(|n| if let SeqNote::Gap { lost, .. } = n { *lost } else { 0 }).sum();
        assert_eq!(gaps, 4);
        assert_eq!(notes.iter().filter(|n| matches!(n, SeqNote::Duplicate(_))).count(), 8);
    }
}
