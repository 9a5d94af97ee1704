//! The cell block codec: a cell's samples grouped by sub-cell, each sub-cell's sorted linear
//! indices as runs of consecutive indices, delta- and varint-coded.
//!
//! A block is `S^3` varints (the byte length of each sub-cell's stream, sub-cell
//! `(sx, sy, sz)` at position `(sz * S + sy) * S + sx`) followed by the streams in that order.
//! A stream is a sequence of runs, each two varints: `gap`, the distance from the end of the
//! previous run (0 before the first) to the run's first index, and `len - 1`.

use crate::format::{get_varint, put_varint};

/// Appends the stream of one sub-cell's sorted, distinct linear indices.
pub(crate) fn encode_stream(indices: &[u64], out: &mut Vec<u8>) {
    let mut prev_end = 0u64;
    let mut i = 0;
    while i < indices.len() {
        let start = indices[i];
        let mut j = i + 1;
        while j < indices.len() && indices[j] == indices[j - 1] + 1 {
            j += 1;
        }
        debug_assert!(start >= prev_end, "indices must be sorted and distinct");
        put_varint(out, start - prev_end);
        put_varint(out, (j - i - 1) as u64);
        prev_end = indices[j - 1] + 1;
        i = j;
    }
}

/// Encodes a block from the per-sub-cell index lists (each sorted and distinct), `S^3` of them.
pub(crate) fn encode_block(subcells: &[&[u64]]) -> Vec<u8> {
    let mut streams = Vec::new();
    let mut lens = Vec::with_capacity(subcells.len());
    for s in subcells {
        let before = streams.len();
        encode_stream(s, &mut streams);
        lens.push((streams.len() - before) as u64);
    }
    let mut out = Vec::with_capacity(streams.len() + lens.len() * 2);
    for l in lens {
        put_varint(&mut out, l);
    }
    out.extend_from_slice(&streams);
    out
}

/// Why a block does not decode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum BlockFault {
    /// The sub-cell length table is cut short or its lengths do not add up to the block.
    Table,
    /// A run's varint is malformed.
    Varint,
    /// A run reaches past the last sample.
    Range,
}

impl BlockFault {
    pub(crate) fn message(self) -> &'static str {
        match self {
            BlockFault::Table => "the sub-cell table does not match the block's length",
            BlockFault::Varint => "a run's varint is malformed",
            BlockFault::Range => "a run reaches past the last sample",
        }
    }
}

/// The byte ranges of the sub-cell streams of a block, written into `ranges` (one per sub-cell).
pub(crate) fn stream_ranges(block: &[u8], ranges: &mut [(usize, usize)]) -> Result<(), BlockFault> {
    let mut pos = 0usize;
    let mut lens_end = 0usize;
    for r in ranges.iter_mut() {
        let l = get_varint(block, &mut pos).ok_or(BlockFault::Table)?;
        let l = usize::try_from(l).map_err(|_| BlockFault::Table)?;
        *r = (lens_end, l);
        lens_end = lens_end.checked_add(l).ok_or(BlockFault::Table)?;
    }
    if pos.checked_add(lens_end) != Some(block.len()) {
        return Err(BlockFault::Table);
    }
    for r in ranges.iter_mut() {
        *r = (pos + r.0, pos + r.0 + r.1);
    }
    Ok(())
}

/// Calls `f(start, len)` for every run of a stream, checking that every run ends at or before
/// `samples`.
#[inline]
pub(crate) fn for_each_run(
    stream: &[u8],
    samples: u64,
    mut f: impl FnMut(u64, u64) -> Result<(), BlockFault>,
) -> Result<(), BlockFault> {
    let mut pos = 0usize;
    let mut prev_end = 0u64;
    while pos < stream.len() {
        let gap = get_varint(stream, &mut pos).ok_or(BlockFault::Varint)?;
        let extra = get_varint(stream, &mut pos).ok_or(BlockFault::Varint)?;
        let start = prev_end.checked_add(gap).ok_or(BlockFault::Range)?;
        let end = start.checked_add(extra).and_then(|e| e.checked_add(1)).ok_or(BlockFault::Range)?;
        if end > samples {
            return Err(BlockFault::Range);
        }
        f(start, end - start)?;
        prev_end = end;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(block: &[u8], subcells: usize, samples: u64) -> Result<Vec<Vec<u64>>, BlockFault> {
        let mut ranges = vec![(0, 0); subcells];
        stream_ranges(block, &mut ranges)?;
        ranges
            .iter()
            .map(|&(a, b)| {
                let mut v = Vec::new();
                for_each_run(&block[a..b], samples, |s, l| {
                    v.extend(s..s + l);
                    Ok(())
                })?;
                Ok(v)
            })
            .collect()
    }

    #[test]
    fn blocks_round_trip_and_runs_are_compact() {
        let subs: Vec<Vec<u64>> = vec![vec![], vec![0, 1, 2, 3, 10, 11, 300], vec![5], vec![1 << 39, (1 << 39) + 1]];
        let refs: Vec<&[u64]> = subs.iter().map(Vec::as_slice).collect();
        let block = encode_block(&refs);
        assert_eq!(decode(&block, 4, 1 << 40).unwrap(), subs);
        // A run of 4 consecutive indices costs two bytes.
        let mut one = Vec::new();
        encode_stream(&[7, 8, 9, 10], &mut one);
        assert_eq!(one, [7, 3]);
    }

    #[test]
    fn damaged_blocks_are_rejected() {
        let subs: Vec<Vec<u64>> = vec![vec![1, 2, 3], vec![40, 50]];
        let refs: Vec<&[u64]> = subs.iter().map(Vec::as_slice).collect();
        let block = encode_block(&refs);
        // Cut short: the table no longer matches.
        assert_eq!(decode(&block[..block.len() - 1], 2, 100), Err(BlockFault::Table));
        // Fewer samples than the runs reach.
        assert_eq!(decode(&block, 2, 50), Err(BlockFault::Range));
        // A varint that never ends.
        let bad = [1u8, 0x80];
        assert_eq!(decode(&bad, 1, 100), Err(BlockFault::Varint));
        // A length table that overflows.
        let huge = [0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01, 0x01];
        assert_eq!(decode(&huge, 2, 100), Err(BlockFault::Table));
    }
}
