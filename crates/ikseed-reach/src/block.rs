//! The cell block codec: the head table (the distinct head indices of the cell's samples), then
//! the cell's samples grouped by sub-cell, each sub-cell's sorted linear indices as runs of
//! consecutive indices, delta- and varint-coded.
//!
//! A block is the head table (two varints, the number of heads and the byte length of their
//! deltas, then one varint per head: the first head, then each head minus the previous one minus
//! one), then `S^3` varints (the byte length of each sub-cell's stream, sub-cell
//! `(sx, sy, sz)` at position `(sz * S + sy) * S + sx`), then the streams in that order.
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

/// Encodes a block from the cell's distinct head indices (ascending) and the per-sub-cell index
/// lists (each sorted and distinct), `S^3` of them.
pub(crate) fn encode_block(heads: &[u64], subcells: &[&[u64]]) -> Vec<u8> {
    let mut deltas = Vec::with_capacity(heads.len());
    let mut next = 0u64;
    for &h in heads {
        debug_assert!(h >= next, "heads must be sorted and distinct");
        put_varint(&mut deltas, h - next);
        next = h + 1;
    }
    let mut streams = Vec::new();
    let mut lens = Vec::with_capacity(subcells.len());
    for s in subcells {
        let before = streams.len();
        encode_stream(s, &mut streams);
        lens.push((streams.len() - before) as u64);
    }
    let mut out = Vec::with_capacity(deltas.len() + streams.len() + lens.len() * 2 + 8);
    put_varint(&mut out, heads.len() as u64);
    put_varint(&mut out, deltas.len() as u64);
    out.extend_from_slice(&deltas);
    for l in lens {
        put_varint(&mut out, l);
    }
    out.extend_from_slice(&streams);
    out
}

/// Why a block does not decode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum BlockFault {
    /// The head table is cut short, malformed, or names a head past the last one.
    Heads,
    /// The head table does not list exactly the heads of the cell's samples.
    HeadsMismatch,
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
            BlockFault::Heads => "the head table is malformed",
            BlockFault::HeadsMismatch => "the head table does not list the heads of the cell's samples",
            BlockFault::Table => "the sub-cell table does not match the block's length",
            BlockFault::Varint => "a run's varint is malformed",
            BlockFault::Range => "a run reaches past the last sample",
        }
    }
}

/// The head table of a block: the number of heads, the bytes of their deltas, and the position
/// where the sub-cell table starts.
#[inline]
pub(crate) fn head_table(block: &[u8]) -> Result<(u64, &[u8], usize), BlockFault> {
    let mut pos = 0usize;
    let count = get_varint(block, &mut pos).ok_or(BlockFault::Heads)?;
    let len = get_varint(block, &mut pos).ok_or(BlockFault::Heads)?;
    let end = usize::try_from(len).ok().and_then(|l| pos.checked_add(l)).ok_or(BlockFault::Heads)?;
    let deltas = block.get(pos..end).ok_or(BlockFault::Heads)?;
    Ok((count, deltas, end))
}

/// Calls `f(head)` for every head of a block's head table (ascending), checking that there are
/// exactly `count` of them, that the deltas fill their bytes, and that every head is below
/// `heads` (the map's head count).
#[inline]
pub(crate) fn for_each_head(count: u64, deltas: &[u8], heads: u64, mut f: impl FnMut(u64)) -> Result<(), BlockFault> {
    let mut pos = 0usize;
    let mut next = 0u64;
    let mut n = 0u64;
    while pos < deltas.len() {
        let b = deltas[pos];
        let d = if b < 0x80 {
            pos += 1;
            b as u64
        } else {
            get_varint(deltas, &mut pos).ok_or(BlockFault::Heads)?
        };
        let h = next.checked_add(d).filter(|&h| h < heads).ok_or(BlockFault::Heads)?;
        f(h);
        next = h + 1;
        n += 1;
    }
    if n != count {
        return Err(BlockFault::Heads);
    }
    Ok(())
}

/// The byte ranges of the sub-cell streams of a block, written into `ranges` (one per sub-cell).
pub(crate) fn stream_ranges(block: &[u8], ranges: &mut [(usize, usize)]) -> Result<(), BlockFault> {
    let (_, _, mut pos) = head_table(block)?;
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

    fn heads(block: &[u8], max: u64) -> Result<Vec<u64>, BlockFault> {
        let (count, deltas, _) = head_table(block)?;
        let mut v = Vec::new();
        for_each_head(count, deltas, max, |h| v.push(h))?;
        Ok(v)
    }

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
        let hs = [0, 1, 7, 200, 1 << 30];
        let block = encode_block(&hs, &refs);
        assert_eq!(decode(&block, 4, 1 << 40).unwrap(), subs);
        assert_eq!(heads(&block, 1 << 31).unwrap(), hs);
        // Five heads in ten bytes of deltas (0, 0, 5, then 192 in two bytes and 2^30 - 201 in five).
        assert_eq!(&block[..5], &[5, 10, 0, 0, 5]);
        // A run of 4 consecutive indices costs two bytes.
        let mut one = Vec::new();
        encode_stream(&[7, 8, 9, 10], &mut one);
        assert_eq!(one, [7, 3]);
    }

    #[test]
    fn damaged_blocks_are_rejected() {
        let subs: Vec<Vec<u64>> = vec![vec![1, 2, 3], vec![40, 50]];
        let refs: Vec<&[u64]> = subs.iter().map(Vec::as_slice).collect();
        let block = encode_block(&[0, 3, 4], &refs);
        // A head past the map's last, or a head count that does not match the deltas.
        assert_eq!(heads(&block, 4), Err(BlockFault::Heads));
        assert_eq!(heads(&block, 5).unwrap(), [0, 3, 4]);
        let mut wrong = block.clone();
        wrong[0] = 2;
        assert_eq!(heads(&wrong, 5), Err(BlockFault::Heads));
        // A head table longer than the block.
        assert_eq!(head_table(&[1, 9, 0]).map(|_| ()), Err(BlockFault::Heads));
        // Cut short: the table no longer matches.
        assert_eq!(decode(&block[..block.len() - 1], 2, 100), Err(BlockFault::Table));
        // Fewer samples than the runs reach.
        assert_eq!(decode(&block, 2, 50), Err(BlockFault::Range));
        // A varint that never ends.
        let bad = [0u8, 0, 1, 0x80];
        assert_eq!(decode(&bad, 1, 100), Err(BlockFault::Varint));
        // A length table that overflows.
        let huge = [0, 0, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01, 0x01];
        assert_eq!(decode(&huge, 2, 100), Err(BlockFault::Table));
    }
}
