//! Reading a map: memory-mapped, lazily verified, radius queries into caller-owned buffers.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::sync::{Arc, OnceLock, PoisonError, RwLock};

use ikseed_kinematics::glam::{DAffine3, DVec3};

use crate::block::{BlockFault, for_each_head, for_each_run, head_table, stream_ranges};
use crate::error::{MapError, Section};
use crate::format::{DIR_ENTRY, DirEntry, FIXED_HEADER, MapHeader, cell_key, key_cell};
use crate::grid::CentreKinematics;
use crate::tail_index::{HeadBlock, HeadFrame, TailIndex};

/// A sample found by a query: its linear grid index. Its wrist centre (arm-base frame) is
/// [`CentreKinematics::centre`] of it, its joint values [`ReachabilityMap::joint_values`]: a
/// query computes neither for the samples it finds (a caller that stops early pays only for
/// those it looks at).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// The linear index of the sample (see [`crate::grid`]).
    pub linear: u64,
}

/// Per-thread scratch space of [`ReachabilityMap::query`]; reuse it so queries allocate nothing.
#[derive(Clone, Debug, Default)]
pub struct QueryWorkspace {
    ranges: Vec<(usize, usize)>,
    /// One bit per head of the map: the heads the visited cells' head tables name (all clear
    /// between queries).
    bits: Vec<u64>,
    /// The heads to test: head and the voxel of the query point in its frame, then head and
    /// the range of the voxel's entries.
    jobs: Vec<Job>,
    /// The order in which the jobs are tested.
    order: Vec<u32>,
    /// The bit-reversal permutation of the largest power of two an order was made from.
    reversed: Vec<u32>,
    /// The tails of one head that pass the prefilter, each with its mark (see `TailIndex::near`).
    kept: Vec<u32>,
    /// The heads of a block's samples, while its head table is verified.
    heads: Vec<u64>,
    /// The tail index last used: the map it belongs to, the query radius (`f64::to_bits`) it
    /// served, and the index.
    index: Option<(u64, u64, Arc<TailIndex>)>,
}

impl QueryWorkspace {
    /// An empty workspace; it grows to the map's sizes on first use.
    pub fn new() -> QueryWorkspace {
        QueryWorkspace::default()
    }
}

/// The bytes of a map: memory-mapped from a file, or owned.
#[derive(Debug)]
enum Storage {
    Mapped(memmap2::Mmap),
    Owned(Vec<u8>),
}

impl Storage {
    fn bytes(&self) -> &[u8] {
        match self {
            Storage::Mapped(m) => m,
            Storage::Owned(v) => v,
        }
    }
}

const UNCHECKED: u8 = 0;
const VERIFIED: u8 = 1;
const BAD_CHECKSUM: u8 = 2;
const BAD_BLOCK: u8 = 3;

/// Slack of the cell and sub-cell tests (m): a sample lies in its cell up to rounding, so the
/// boxes a query visits are grown by this much.
const BOX_SLACK: f64 = 1e-9;

/// Slack of the head-frame prefilter (m): far above the rounding of a rigid transform of
/// arm-sized coordinates (~1e-15 m), far below any radius of interest.
const PREFILTER_SLACK: f64 = 1e-9;

/// The largest radius and point coordinate a query accepts (m); beyond it a query gives no
/// samples. Far below the single-precision range (3.4e38) its lookup runs in.
const MAX_INPUT: f64 = 1e30;

/// One cell of the directory, as [`ReachabilityMap::cells`] lists it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellInfo {
    /// The cell's (x, y, z) index: it covers `[i c, (i + 1) c)` on each axis.
    pub index: [i32; 3],
    /// The number of samples.
    pub samples: u32,
    /// The block's length in bytes.
    pub bytes: u32,
}

/// A reachability map opened for reading: the header and directory are parsed and validated;
/// cell blocks are read (and their checksums verified, once) when a query first needs them.
///
/// The map is `Sync`: share one between threads, each with its own [`QueryWorkspace`].
#[derive(Debug)]
pub struct ReachabilityMap {
    storage: Storage,
    path: Option<PathBuf>,
    header: MapHeader,
    keys: Vec<u64>,
    entries: Vec<DirEntry>,
    state: Vec<AtomicU8>,
    /// Per cell, once a query has read its (verified) head table: the table as a bitmap over
    /// the head indices, from word `.0` on (memory only; a query ORs it into its own).
    head_bits: Vec<OnceLock<(usize, Box<[u64]>)>>,
    kin: CentreKinematics,
    /// The head table's frames in the lookup's single precision, one by one and four by four.
    head_frames: Vec<HeadFrame>,
    head_blocks: Vec<HeadBlock>,
    cell_lo: [i64; 3],
    cell_hi: [i64; 3],
    /// Distinguishes this map from every other in a [`QueryWorkspace`]'s cached tail index.
    id: u64,
    /// The tail indices of the radii queried so far (at most [`MAX_INDICES`], oldest dropped).
    indices: RwLock<Vec<Arc<TailIndex>>>,
}

/// The most tail indices (distinct index radii) a map keeps.
const MAX_INDICES: usize = 8;

/// The radius a query's tail index is built for: the smallest `1 cm * 2^(k/4)` (integer `k`,
/// `k >= -40`) not below the query's, so that a few indices serve queries of any radii and the
/// common radii (5 mm, 1 cm, 2 cm) exactly. A larger index radius only lets more tails reach the
/// exact test.
fn index_radius(radius: f64) -> f64 {
    let step = |k: i32| 0.01 * 2f64.powf(f64::from(k) / 4.0);
    if radius <= step(-40) {
        return step(-40);
    }
    let mut k = ((4.0 * (radius / 0.01).log2()).ceil() as i32).saturating_sub(1);
    while step(k) < radius {
        k += 1;
    }
    step(k)
}

static NEXT_MAP_ID: AtomicU64 = AtomicU64::new(0);

impl ReachabilityMap {
    /// Opens a map file: maps it into memory and validates the header and the directory (every
    /// block's offset and length against the file's size). Cell blocks are not touched.
    pub fn open(path: impl AsRef<Path>) -> Result<ReachabilityMap, MapError> {
        let path = path.as_ref();
        let wrap = |e: MapError| e.in_file(path);
        // A regular file only: a folder is refused, and a FIFO before it could block.
        let mut file = ikseed_fs::open_regular(path).map_err(|e| wrap(MapError::Io(e)))?;
        let len = file.metadata().map_err(|e| wrap(MapError::Io(e)))?.len();
        let storage = if len < FIXED_HEADER as u64 {
            // Too short to be a map; read it to report what is missing.
            let mut bytes = Vec::new();
            std::io::Read::read_to_end(&mut file, &mut bytes).map_err(|e| wrap(MapError::Io(e)))?;
            Storage::Owned(bytes)
        } else {
            // SAFETY: the mapping is read-only and every access goes through bounds-checked
            // slices of it. The writer never changes a finished map in place (it renames a new
            // file over the old one), so the bytes stay as validated while the map is open. A
            // third party truncating the file under us would make the OS signal the reading
            // thread, as it would for any memory-mapped reader.
            Storage::Mapped(unsafe { memmap2::Mmap::map(&file) }.map_err(|e| wrap(MapError::Io(e)))?)
        };
        let mut map = Self::from_storage(storage).map_err(wrap)?;
        map.path = Some(path.to_path_buf());
        Ok(map)
    }

    /// A map from bytes in memory (validated like [`ReachabilityMap::open`]).
    pub fn from_bytes(bytes: Vec<u8>) -> Result<ReachabilityMap, MapError> {
        Self::from_storage(Storage::Owned(bytes))
    }

    fn from_storage(storage: Storage) -> Result<ReachabilityMap, MapError> {
        let buf = storage.bytes();
        let len = buf.len() as u64;
        let header = MapHeader::decode(buf)?;
        if len < header.file_len {
            let section = if len < header.data_offset { Section::Directory } else { Section::Block };
            let needed = if len < header.data_offset { header.data_offset } else { header.file_len };
            return Err(MapError::Truncated { section, needed, len });
        }
        let invalid = |section: Section, message: String| MapError::Invalid { section, cell: None, message };
        if len > header.file_len {
            return Err(invalid(
                Section::Header,
                format!("the file has {len} bytes, the header says {}", header.file_len),
            ));
        }
        let dir = buf
            .get(header.directory_offset as usize..header.data_offset as usize)
            .ok_or(MapError::Truncated { section: Section::Directory, needed: header.data_offset, len })?;
        if crc32fast::hash(dir) != header.directory_crc {
            return Err(MapError::Checksum { section: Section::Directory, cell: None });
        }
        let kin =
            CentreKinematics::new(&header.joints, header.head_joints, header.tail, header.centre).ok_or_else(|| {
                invalid(Section::Header, format!("{} head joints do not fit the grid", header.head_joints))
            })?;
        let mut entries = Vec::with_capacity(header.cells as usize);
        let mut next = header.data_offset;
        let mut samples = 0u64;
        for (i, b) in dir.chunks_exact(DIR_ENTRY).enumerate() {
            let e = DirEntry::decode(b).expect("32-byte chunks");
            let cell = key_cell(e.key).filter(|c| cell_key(c.map(i64::from)) == Some(e.key));
            let Some(cell) = cell else {
                return Err(invalid(Section::Directory, format!("entry {i}: key {:#x} is not a cell key", e.key)));
            };
            let at = |message: String| MapError::Invalid { section: Section::Directory, cell: Some(cell), message };
            if let Some(prev) = entries.last().map(|p: &DirEntry| p.key)
                && e.key <= prev
            {
                return Err(at("the directory is not sorted by cell key".into()));
            }
            if e.offset != next {
                return Err(at(format!("the block is at offset {}, expected {next}", e.offset)));
            }
            next = e.offset.checked_add(e.len as u64).filter(|&n| n <= header.file_len).ok_or_else(|| {
                at(format!(
                    "the block ({} bytes at {}) ends past the file ({} bytes)",
                    e.len, e.offset, header.file_len
                ))
            })?;
            if e.count == 0 {
                return Err(at("an empty cell is listed".into()));
            }
            samples += e.count as u64;
            entries.push(e);
        }
        if next != header.file_len {
            return Err(invalid(
                Section::Directory,
                format!("the blocks end at {next}, the file at {}", header.file_len),
            ));
        }
        if samples != header.samples {
            return Err(invalid(
                Section::Directory,
                format!("the cells hold {samples} samples, the header says {}", header.samples),
            ));
        }
        // The box of the cells that exist (the directory is the truth, not the header's bounds).
        let mut cell_lo = [i64::MAX; 3];
        let mut cell_hi = [i64::MIN; 3];
        for e in &entries {
            let c = key_cell(e.key).expect("validated above");
            for a in 0..3 {
                cell_lo[a] = cell_lo[a].min(c[a] as i64);
                cell_hi[a] = cell_hi[a].max(c[a] as i64);
            }
        }
        let keys = entries.iter().map(|e| e.key).collect();
        let state = (0..entries.len()).map(|_| AtomicU8::new(UNCHECKED)).collect();
        let head_bits = (0..entries.len()).map(|_| OnceLock::new()).collect();
        let head_frames: Vec<HeadFrame> = kin.tables().0.iter().map(HeadFrame::new).collect();
        let head_blocks = HeadBlock::blocks(&head_frames);
        Ok(ReachabilityMap {
            storage,
            path: None,
            header,
            keys,
            entries,
            state,
            head_bits,
            kin,
            head_frames,
            head_blocks,
            cell_lo,
            cell_hi,
            id: NEXT_MAP_ID.fetch_add(1, Ordering::Relaxed),
            indices: RwLock::new(Vec::new()),
        })
    }

    /// The memory held by the tail indices of the radii queried so far (bytes): each is built
    /// on the first query that needs it (see [`ReachabilityMap::query`]).
    pub fn tail_index_bytes(&self) -> usize {
        self.indices.read().unwrap_or_else(PoisonError::into_inner).iter().map(|i| i.memory()).sum()
    }

    /// The memory held by the head tables decoded so far (bytes): each cell's table is decoded
    /// into a bitmap over the head indices on the first query that reads it, and kept (at most
    /// the cell count times the head count / 8).
    pub fn head_bitmap_bytes(&self) -> usize {
        self.head_bits.iter().filter_map(OnceLock::get).map(|(_, b)| b.len() * 8).sum()
    }

    /// The file the map was opened from, if any.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The header.
    pub fn header(&self) -> &MapHeader {
        &self.header
    }

    /// The centre tables (grids, wrist centres and lower-arm poses of samples).
    pub fn kinematics(&self) -> &CentreKinematics {
        &self.kin
    }

    /// The number of samples.
    pub fn num_samples(&self) -> u64 {
        self.header.samples
    }

    /// The number of non-empty cells.
    pub fn num_cells(&self) -> usize {
        self.entries.len()
    }

    /// The file's length in bytes.
    pub fn file_len(&self) -> u64 {
        self.header.file_len
    }

    /// The cells of the directory, in key order (z, then y, then x).
    pub fn cells(&self) -> impl ExactSizeIterator<Item = CellInfo> + '_ {
        self.entries.iter().map(|e| CellInfo {
            index: key_cell(e.key).expect("keys were validated at open"),
            samples: e.count,
            bytes: e.len,
        })
    }

    /// The joint values of a sample (one per sampled joint, in chain order), into `out`.
    pub fn joint_values(&self, linear: u64, out: &mut [f64]) {
        self.kin.values(linear, out);
    }

    /// The pose of the lower-arm link of a sample in the arm-base frame.
    pub fn lower_arm_pose(&self, linear: u64) -> DAffine3 {
        self.kin.lower_arm_pose(linear)
    }

    fn wrap(&self, e: MapError) -> MapError {
        match &self.path {
            Some(p) => e.in_file(p),
            None => e,
        }
    }

    /// The bytes of cell `i`'s block, verified (checksum and structure) on first use.
    fn block(&self, i: usize, ws: &mut QueryWorkspace) -> Result<&[u8], MapError> {
        let e = &self.entries[i];
        let bytes = self
            .storage
            .bytes()
            .get(e.offset as usize..(e.offset + e.len as u64) as usize)
            .expect("block ranges were validated at open");
        let cell = key_cell(e.key);
        match self.state[i].load(Ordering::Acquire) {
            VERIFIED => return Ok(bytes),
            BAD_CHECKSUM => return Err(MapError::Checksum { section: Section::Block, cell }),
            BAD_BLOCK => {
                return Err(MapError::Invalid {
                    section: Section::Block,
                    cell,
                    message: "the block does not decode".into(),
                });
            }
            _ => {}
        }
        if crc32fast::hash(bytes) != e.crc {
            self.state[i].store(BAD_CHECKSUM, Ordering::Release);
            return Err(MapError::Checksum { section: Section::Block, cell });
        }
        let mut check = || -> Result<u64, BlockFault> {
            let s3 = self.subcells();
            ws.ranges.resize(s3, (0, 0));
            stream_ranges(bytes, &mut ws.ranges)?;
            let mut n = 0u64;
            let tail_n = self.kin.tail_count();
            ws.heads.clear();
            for &(a, b) in &ws.ranges {
                for_each_run(&bytes[a..b], self.header.samples, |start, len| {
                    n += len;
                    ws.heads.extend(start / tail_n..=(start + len - 1) / tail_n);
                    Ok(())
                })?;
            }
            ws.heads.sort_unstable();
            ws.heads.dedup();
            let (count, deltas, _) = head_table(bytes)?;
            let mut k = 0usize;
            let mut same = count == ws.heads.len() as u64;
            for_each_head(count, deltas, self.kin.head_count(), |h| {
                same &= ws.heads.get(k) == Some(&h);
                k += 1;
            })?;
            if !same {
                return Err(BlockFault::HeadsMismatch);
            }
            Ok(n)
        };
        let fault = match check() {
            Ok(n) if n == e.count as u64 => None,
            Ok(n) => Some(format!("the block holds {n} samples, the directory says {}", e.count)),
            Err(f) => Some(f.message().to_string()),
        };
        if let Some(message) = fault {
            self.state[i].store(BAD_BLOCK, Ordering::Release);
            return Err(MapError::Invalid { section: Section::Block, cell, message });
        }
        self.state[i].store(VERIFIED, Ordering::Release);
        Ok(bytes)
    }

    fn subcells(&self) -> usize {
        let s = self.header.subdivisions as usize;
        s * s * s
    }

    /// Checks the checksum of every cell block: the whole file, read once, at memory speed and
    /// in parallel (about 3 ms for a 24 MB 2-degree map on one core), without decoding it. It catches what storage or a
    /// copy can do to a file (flipped bits, a truncated or zeroed range) up front, where a query
    /// would only meet it in the cells it visits; [`verify`](Self::verify) also decodes every
    /// block. A block that passes is still checked in full when a query first reads it.
    pub fn verify_checksums(&self) -> Result<(), MapError> {
        use rayon::prelude::*;
        let bytes = self.storage.bytes();
        // In parallel; the damaged block reported is the first in directory order.
        let bad = self
            .entries
            .par_iter()
            .find_first(|e| crc32fast::hash(&bytes[e.offset as usize..(e.offset + e.len as u64) as usize]) != e.crc);
        match bad {
            Some(e) => Err(self.wrap(MapError::Checksum { section: Section::Block, cell: key_cell(e.key) })),
            None => Ok(()),
        }
    }

    /// Checks every cell block (checksum and structure), then the header's fields against the
    /// samples (the whole file, read once): the cells hold `samples` samples in all, as many as
    /// the joint grids make; the wrist centres of the first and last sample of every run of
    /// consecutive samples lie in the cell that holds them and within the header's bounds; the
    /// arm description parses. The work is bounded by the file's size, not its sample count.
    pub fn verify(&self) -> Result<(), MapError> {
        let mut ws = QueryWorkspace::new();
        for i in 0..self.entries.len() {
            self.block(i, &mut ws).map_err(|e| self.wrap(e))?;
        }
        self.verify_header_fields(&mut ws).map_err(|e| self.wrap(e))
    }

    fn verify_header_fields(&self, ws: &mut QueryWorkspace) -> Result<(), MapError> {
        let h = &self.header;
        let header = |message: String| MapError::Invalid { section: Section::Header, cell: None, message };
        let total: u64 = self.entries.iter().map(|e| e.count as u64).sum();
        if total != h.samples {
            return Err(header(format!("the cells hold {total} samples, the header says {}", h.samples)));
        }
        let grid = h.joints.iter().fold(1u128, |p, j| p * j.grid.count as u128);
        if grid != h.samples as u128 {
            return Err(header(format!("the joint grids make {grid} samples, the header says {}", h.samples)));
        }
        crate::arm::ArmDescription::from_toml(&h.arm_toml)
            .map_err(|e| header(format!("the arm description does not parse: {e}")))?;
        let c = h.cell_size;
        // Centres are computed as the build computes them; a tolerance covers a centre on a cell
        // boundary that another rounding puts in the neighbour.
        let tol = 1e-9 * (1.0 + h.bounds_min.abs().max(h.bounds_max.abs()).max_element());
        let (lo, hi) = (h.bounds_min - DVec3::splat(tol), h.bounds_max + DVec3::splat(tol));
        let mut ranges = vec![(0usize, 0usize); self.subcells()];
        for i in 0..self.entries.len() {
            let e = &self.entries[i];
            let Some(cell) = key_cell(e.key) else { continue };
            let bytes = self.block(i, ws)?;
            let (cmin, cmax) =
                (DVec3::from_array(cell.map(|k| k as f64 * c)), DVec3::from_array(cell.map(|k| (k + 1) as f64 * c)));
            let (cmin, cmax) = (cmin - DVec3::splat(tol), cmax + DVec3::splat(tol));
            let block = |message: String| MapError::Invalid { section: Section::Block, cell: Some(cell), message };
            let mut fault: Option<MapError> = None;
            stream_ranges(bytes, &mut ranges).map_err(|f| block(f.message().into()))?;
            for &(a, b) in &ranges {
                for_each_run(&bytes[a..b], h.samples, |start, len| {
                    // The ends of every run: work bounded by the file's size (a run may stand
                    // for billions of samples), and a wrong cell or bound shows at a run's end.
                    for l in [start, start + len - 1] {
                        let p = self.kin.centre(l);
                        if fault.is_none() && !(p.cmpge(cmin).all() && p.cmple(cmax).all()) {
                            fault = Some(block(format!("sample {l}'s wrist centre {p} is outside the cell")));
                        } else if fault.is_none() && !(p.cmpge(lo).all() && p.cmple(hi).all()) {
                            fault = Some(header(format!(
                                "sample {l}'s wrist centre {p} is outside the bounds [{}, {}]",
                                h.bounds_min, h.bounds_max
                            )));
                        }
                    }
                    Ok(())
                })
                .map_err(|f| block(f.message().into()))?;
            }
            if let Some(f) = fault {
                return Err(f);
            }
        }
        Ok(())
    }

    /// The tail index for a query of `query_radius` (built for [`index_radius`] of it): the
    /// workspace's, else the map's, else built and kept.
    fn tail_index(&self, query_radius: f64, ws: &mut QueryWorkspace) -> Arc<TailIndex> {
        if let Some((id, r, idx)) = &ws.index
            && *id == self.id
            && *r == query_radius.to_bits()
        {
            return Arc::clone(idx);
        }
        let radius = index_radius(query_radius);
        let bits = radius.to_bits();
        let found = {
            let list = self.indices.read().unwrap_or_else(PoisonError::into_inner);
            list.iter().find(|i| i.radius_bits() == bits).cloned()
        };
        let idx = found.unwrap_or_else(|| {
            let mut list = self.indices.write().unwrap_or_else(PoisonError::into_inner);
            if let Some(i) = list.iter().find(|i| i.radius_bits() == bits) {
                return Arc::clone(i);
            }
            let head_reach = self.head_frames.iter().map(HeadFrame::reach).fold(0.0, f64::max);
            let idx = Arc::new(TailIndex::new(self.kin.tables().1, radius, radius + PREFILTER_SLACK, head_reach));
            if list.len() == MAX_INDICES {
                list.remove(0);
            }
            list.push(Arc::clone(&idx));
            idx
        });
        ws.index = Some((self.id, query_radius.to_bits(), Arc::clone(&idx)));
        idx
    }

    /// Sets the bit of every head in cell `i`'s head table; `words` tracks the lowest and
    /// highest word set. The table is decoded once per cell into a bitmap that later queries
    /// OR into theirs.
    fn mark_heads(&self, i: usize, ws: &mut QueryWorkspace, words: &mut (usize, usize)) -> Result<(), MapError> {
        let (first, cell_bits) = match self.head_bits[i].get() {
            Some(b) => b,
            None => {
                let block = self.block(i, ws).map_err(|e| self.wrap(e))?;
                let cell = key_cell(self.keys[i]);
                let bad = |f: BlockFault| {
                    self.wrap(MapError::Invalid { section: Section::Block, cell, message: f.message().into() })
                };
                let (count, deltas, _) = head_table(block).map_err(bad)?;
                let mut heads = Vec::with_capacity(count.min(1 << 20) as usize);
                // The block was verified: its heads are in range.
                for_each_head(count, deltas, self.kin.head_count(), |h| heads.push(h)).map_err(bad)?;
                let (lo, hi) = match (heads.first(), heads.last()) {
                    (Some(&a), Some(&b)) => ((a >> 6) as usize, (b >> 6) as usize),
                    _ => (0, 0),
                };
                let mut bits = vec![0u64; hi + 1 - lo];
                for h in heads {
                    bits[(h >> 6) as usize - lo] |= 1 << (h & 63);
                }
                let _ = self.head_bits[i].set((lo, bits.into_boxed_slice()));
                self.head_bits[i].get().expect("set just above, by this thread or another")
            }
        };
        let (lo, hi) = words;
        for (w, &b) in ws.bits[*first..*first + cell_bits.len()].iter_mut().zip(cell_bits.iter()) {
            *w |= b;
        }
        if cell_bits.iter().any(|&b| b != 0) {
            *lo = (*lo).min(*first);
            *hi = (*hi).max(*first + cell_bits.len() - 1);
        }
        Ok(())
    }

    /// Every sample whose wrist centre lies within `radius` of `point` (arm-base frame), written
    /// into `out` (cleared first), each once, in a deterministic order: head by head, the heads
    /// in the bit-reversed order of their rank (so that consecutive samples come from distant
    /// heads: a caller that stops at the first good sample finds one sooner than in linear order,
    /// which visits one extreme of the first joints first), each head's tails ascending. Visits
    /// every cell the sphere touches and reads its head table; for each head named, moves the
    /// point into the head's frame and looks up the tails near it in a tail index (built, on the
    /// first query that needs it, for the radius rounded up to a step of `1 cm * 2^(k/4)`, and
    /// kept: eight at most). A single-precision prefilter keeps the tails that may be within the
    /// radius and marks those that surely are (all but the few within some 10 um of the sphere);
    /// the others are decided by the exact distance of the sample's centre as the builder
    /// computes it ([`CentreKinematics::centre`], the same to the last bit), so the result equals
    /// a brute-force scan. A point or radius that is not finite, a negative radius, or values
    /// beyond 1e30 m give no samples. Allocates nothing once `ws` and `out` have grown (and the
    /// radius's index is built). Errors only for a damaged cell block.
    pub fn query(
        &self,
        point: DVec3,
        radius: f64,
        ws: &mut QueryWorkspace,
        out: &mut Vec<Candidate>,
    ) -> Result<(), MapError> {
        out.clear();
        if !(point.abs().max_element() <= MAX_INPUT && (0.0..=MAX_INPUT).contains(&radius)) {
            return Ok(());
        }
        let c = self.header.cell_size;
        let reach = radius + BOX_SLACK;
        let lo_f = (point - DVec3::splat(reach)) / c;
        let hi_f = (point + DVec3::splat(reach)) / c;
        let mut lo = [0i64; 3];
        let mut hi = [0i64; 3];
        for a in 0..3 {
            lo[a] = (lo_f[a].floor().max(self.cell_lo[a] as f64)) as i64;
            hi[a] = (hi_f[a].floor().min(self.cell_hi[a] as f64)) as i64;
            if lo[a] > hi[a] {
                return Ok(());
            }
        }
        let p = point.to_array();
        // Whether cell `c`'s box lies within `reach` of the point.
        let touches = |c: [i64; 3]| {
            let mut d2 = 0.0;
            for a in 0..3 {
                let (b0, b1) = (c[a] as f64 * self.header.cell_size, (c[a] + 1) as f64 * self.header.cell_size);
                let d = if p[a] < b0 {
                    b0 - p[a]
                } else if p[a] > b1 {
                    p[a] - b1
                } else {
                    0.0
                };
                d2 += d * d;
            }
            d2 <= reach * reach
        };
        let heads_n = self.kin.head_count() as usize;
        if ws.bits.len() < heads_n.div_ceil(64) {
            ws.bits.resize(heads_n.div_ceil(64), 0);
        }
        let mut words = (usize::MAX, 0usize);
        let cells = (0..3).map(|a| (hi[a] - lo[a] + 1) as u128).product::<u128>();
        let marked = if cells > self.entries.len() as u128 {
            // A sphere wider than the map (or a crafted directory): test the existing cells.
            (0..self.entries.len()).try_for_each(|i| {
                let c = key_cell(self.keys[i]).expect("keys were validated at open").map(i64::from);
                if (0..3).all(|a| c[a] >= lo[a] && c[a] <= hi[a]) && touches(c) {
                    self.mark_heads(i, ws, &mut words)?;
                }
                Ok(())
            })
        } else {
            let mut r = Ok(());
            'cells: for cz in lo[2]..=hi[2] {
                for cy in lo[1]..=hi[1] {
                    for cx in lo[0]..=hi[0] {
                        let Some(key) = cell_key([cx, cy, cz]) else { continue };
                        if touches([cx, cy, cz])
                            && let Ok(i) = self.keys.binary_search(&key)
                            && let Err(e) = self.mark_heads(i, ws, &mut words)
                        {
                            r = Err(e);
                            break 'cells;
                        }
                    }
                }
            }
            r
        };
        if words.0 > words.1 {
            return marked;
        }
        if let Err(e) = marked {
            ws.bits[words.0..=words.1].fill(0);
            return Err(e);
        }
        let index = self.tail_index(radius, ws);
        let tail_n = self.kin.tail_count();
        // First every marked head's voxel (single precision, four heads at a time, no memory
        // read but the heads' frames), then every voxel's list bounds (independent loads, each
        // list's first entry prefetched), then the tests, so that the memory reads of many heads
        // overlap. Every lane of a block with a marked head is written, the next slot after it
        // only if its head is marked, and a head is kept when its voxel's list is not empty (no
        // branch on either).
        if ws.jobs.len() < heads_n + 4 {
            ws.jobs.resize(heads_n + 4, Job::default());
        }
        let mut jn = 0;
        let point_f = point.as_vec3a();
        let grid = index.grid();
        // Local slices, so that the loop keeps their bounds in registers.
        let (blocks, jobs) = (&self.head_blocks[..], &mut ws.jobs[..]);
        for (w, word) in ws.bits[words.0..=words.1].iter_mut().enumerate() {
            let mut bits = std::mem::take(word);
            while bits != 0 {
                // The lowest block of four heads with a marked one.
                let q = bits.trailing_zeros() / 4;
                let lanes = (bits >> (4 * q)) as u32 & 15;
                bits &= !(15 << (4 * q));
                let b = (words.0 + w) * 16 + q as usize;
                let voxels = blocks[b].voxels(point_f, &grid);
                // `jn` counts the marked heads so far, at most `heads_n`, so `jn + 3` is a slot;
                // `c <= lane < 4` counts this block's.
                let slots = &mut jobs[jn..jn + 4];
                let mut c = 0;
                for lane in 0..4 {
                    slots[c & 3] = Job { head: (4 * b + lane) as u32, start: voxels[lane], end: 0 };
                    c += (lanes >> lane) as usize & 1;
                }
                jn += c;
            }
        }
        let jn = locate(&index, &mut ws.jobs[..jn]);
        let r2 = radius * radius;
        let sure2 = index.sure2(radius);
        ws.kept.resize(index.longest(), 0);
        // Heads in bit-reversed rank order (see above): on the front-grasp benchmark, linear
        // order made the seed generator's early-stopping searches 12% slower than the version-1
        // map's spatial order, this order 6-8% faster.
        let p2 = jn.next_power_of_two();
        if ws.order.len() < p2 {
            ws.order.resize(p2, 0);
        }
        // The bit-reversal permutation of `0..p2` from that of the largest power of two so far
        // (kept in the workspace): the `log2 p2` low bits of `i`, reversed, are the high bits of
        // `i` reversed in more bits.
        if ws.reversed.len() < p2 {
            bit_reversal(p2, &mut ws.reversed);
        }
        let shift = (ws.reversed.len() / p2).trailing_zeros();
        let mut on = 0;
        for &j in &ws.reversed[..p2] {
            let j = j >> shift;
            ws.order[on] = j;
            on += ((j as usize) < jn) as usize;
        }
        const AHEAD: usize = 6;
        let (order, jobs, kept) = (&ws.order[..on], &ws.jobs[..jn], &mut ws.kept[..]);
        let frames = &self.head_frames[..];
        for m in 0..on {
            if let Some(&next) = order.get(m + AHEAD) {
                let j = jobs[next as usize];
                index.prefetch((j.start, j.end));
            }
            let Job { head: h, start, end } = jobs[order[m] as usize];
            let (local, range) = (frames[h as usize].local(point_f), (start, end));
            let n = index.near(range, local, sure2, kept);
            // Every candidate written into the spare capacity, the next one after it only if
            // its sample is within the radius: surely by the prefilter (almost every one), else
            // by the exact test, with the wrist centre as the builder computes it.
            out.reserve(n);
            let spare = &mut out.spare_capacity_mut()[..n];
            let base = h as u64 * tail_n;
            let mut k = 0;
            for &e in &kept[..n] {
                let t = e >> 1;
                debug_assert!(k < spare.len());
                // SAFETY: `k` counts the candidates kept so far, at most the number tested
                // before this one, so `k < n = spare.len()`.
                unsafe { spare.get_unchecked_mut(k) }.write(Candidate { linear: base + t as u64 });
                // The index was built from this map's tail table (`tail_index`): its entries
                // are tail numbers.
                let inside = e & 1 == 1 || (self.kin.centre_of(h as u64, t as u64) - point).length_squared() <= r2;
                k += inside as usize;
            }
            // SAFETY: `k <= n` slots of the spare capacity were written just above.
            unsafe { out.set_len(out.len() + k) };
        }
        Ok(())
    }
}

/// The bit-reversal permutation of `0..n` (`n` a power of two) into `out`: entry `i` is `i`
/// with its `log2 n` bits reversed.
fn bit_reversal(n: usize, out: &mut Vec<u32>) {
    debug_assert!(n.is_power_of_two());
    out.clear();
    out.push(0);
    let half = n as u32 / 2;
    for i in 1..n {
        out.push((out[i >> 1] >> 1) | if i & 1 == 1 { half } else { 0 });
    }
}

/// A head to test: its number and the voxel of the query point in its frame (`start`), then,
/// after [`locate`], the range of the voxel's list, `start..end`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Job {
    head: u32,
    start: u32,
    end: u32,
}

/// Replaces each job's voxel by its list's entries and keeps the jobs whose list is not empty,
/// in order; returns how many. With the processor's population count when it has one (the list
/// bounds need one per head).
fn locate(index: &TailIndex, jobs: &mut [Job]) -> usize {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("popcnt") {
        /// [`locate_with`], compiled for processors with `popcnt`.
        #[target_feature(enable = "popcnt")]
        fn with_popcnt(index: &TailIndex, jobs: &mut [Job]) -> usize {
            locate_with(index, jobs)
        }
        // SAFETY: the processor has `popcnt` (checked just above).
        return unsafe { with_popcnt(index, jobs) };
    }
    locate_with(index, jobs)
}

#[inline(always)]
fn locate_with(index: &TailIndex, jobs: &mut [Job]) -> usize {
    let mut kept = 0;
    for j in 0..jobs.len() {
        let Job { head, start: v, .. } = jobs[j];
        let (start, end) = index.range_of(v);
        jobs[kept] = Job { head, start, end };
        kept += (start < end) as usize;
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::{Job, bit_reversal, index_radius, locate, locate_with};
    use crate::tail_index::TailIndex;
    use crate::tail_index::tests::spiral;
    use ikseed_kinematics::glam::DVec3;

    #[test]
    fn the_bit_reversal_permutation_reverses_the_bits() {
        let mut out = Vec::new();
        for bits in 0..13 {
            let n = 1usize << bits;
            bit_reversal(n, &mut out);
            let want: Vec<u32> =
                (0..n).map(|i| if bits == 0 { 0 } else { (i.reverse_bits() >> (usize::BITS - bits)) as u32 }).collect();
            assert_eq!(out, want, "{n}");
            // The query's order for `n` from a larger table, shifted (see `query`).
            let mut larger = Vec::new();
            bit_reversal(n << 3, &mut larger);
            assert_eq!(larger[..n].iter().map(|j| j >> 3).collect::<Vec<_>>(), want, "{n} from {}", n << 3);
        }
    }

    /// The dispatched list lookup (with `popcnt` where the processor has it) keeps the same
    /// jobs with the same ranges as the portable one, and keeps exactly those with tails.
    #[test]
    fn the_list_lookup_is_the_same_with_and_without_popcnt() {
        let tails = spiral(2000, 0.05, 0.013);
        let index = TailIndex::new(&tails, 0.01, 0.01, 0.0);
        let points: Vec<_> = (0..3000u32)
            .map(|h| (tails[(h as usize * 7) % tails.len()] + DVec3::splat(0.0004 * (h % 50) as f64 - 0.01)).as_vec3a())
            .collect();
        let jobs: Vec<Job> =
            points.iter().enumerate().map(|(h, &p)| Job { head: h as u32, start: index.voxel(p), end: 0 }).collect();
        let (mut a, mut b) = (jobs.clone(), jobs.clone());
        let (na, nb) = (locate(&index, &mut a), locate_with(&index, &mut b));
        assert_eq!(a[..na], b[..nb]);
        let want: Vec<(u32, (u32, u32))> =
            (0..jobs.len() as u32).filter_map(|h| index.lookup(points[h as usize]).map(|range| (h, range))).collect();
        assert_eq!(a[..na].iter().map(|j| (j.head, (j.start, j.end))).collect::<Vec<_>>(), want);
        assert!(na > 100 && na < jobs.len(), "{na}");
    }

    #[test]
    fn index_radii_are_steps_just_above_the_query_radius() {
        assert_eq!(index_radius(0.01), 0.01);
        assert_eq!(index_radius(0.005), 0.005);
        assert_eq!(index_radius(0.02), 0.02);
        assert_eq!(index_radius(0.0), index_radius(1e-9));
        assert!(index_radius(0.0) > 0.0 && index_radius(0.0) < 1e-4);
        let mut r = 1e-5;
        while r < 1e3 {
            let i = index_radius(r);
            assert!(i >= r && i < r * 2f64.powf(0.25) * (1.0 + 1e-12), "{r} -> {i}");
            r *= 1.037;
        }
        // Radii of one step share an index; the step's own value is its radius.
        assert_eq!(index_radius(0.0101), index_radius(0.0118));
        assert!(index_radius(1e100) >= 1e100 && index_radius(1e100).is_finite());
    }
}
