//! The map file's byte layout: header, cell directory and cell blocks, all little-endian.
//! `docs/reachability-map-format.md` specifies it; this module is its one implementation.
//!
//! Every read goes through checked slices (`get(..)`), and every offset, length, count and
//! checksum is validated before it is used: a damaged file gives a [`MapError`], never a panic
//! or an out-of-bounds read.

use ikseed_kinematics::glam::{DAffine3, DMat3, DVec3};

use crate::arm::ArmJointKind;
use crate::error::{MapError, Section};
use crate::grid::{JointGrid, JointSpec, MAX_ARM_JOINTS, MAX_SAMPLES};

/// The first eight bytes of every map file.
pub const MAGIC: [u8; 8] = *b"IKSEEDRM";

/// The format version this crate writes and reads.
pub const VERSION: u32 = 2;

/// The length of the fixed part of the header (before the joint records).
pub(crate) const FIXED_HEADER: usize = 264;

/// The length of one directory entry.
pub const DIR_ENTRY: usize = 32;

/// The largest header a reader accepts (1 MiB).
const MAX_HEADER: u32 = 1 << 20;

/// The largest number of sub-cells per axis.
pub const MAX_SUBDIVISIONS: u32 = 16;

/// The smallest cell edge (m): 0.1 mm.
pub const MIN_CELL: f64 = 1e-4;

/// The largest cell edge (m).
pub const MAX_CELL: f64 = 1e3;

/// The bias added to each cell coordinate in a cell key: coordinates lie in `[-2^20, 2^20)`.
pub const KEY_BIAS: i64 = 1 << 20;

/// The codec of the cell blocks: run-length + delta + LEB128 varints (see the format document).
pub const CODEC_VARINT_RUNS: u32 = 0;

/// Packs cell coordinates into a directory key: `(z + B) << 42 | (y + B) << 21 | (x + B)`.
/// Keys sort by z, then y, then x.
#[inline]
pub fn cell_key(c: [i64; 3]) -> Option<u64> {
    let ok = |v: i64| (-KEY_BIAS..KEY_BIAS).contains(&v);
    if !(ok(c[0]) && ok(c[1]) && ok(c[2])) {
        return None;
    }
    let b = |v: i64| (v + KEY_BIAS) as u64;
    Some((b(c[2]) << 42) | (b(c[1]) << 21) | b(c[0]))
}

/// Recomputes, in place, every checksum of a map file's bytes that its offsets allow: each
/// block's CRC in the directory, the directory CRC and the header CRC. For tests of damage
/// behind valid checksums (what a faulty writer, not storage, would leave): after an edit the
/// file then passes the checksums and meets the structural checks behind them. Offsets that do
/// not fit the bytes are left alone, and so is everything else.
pub fn recompute_checksums(b: &mut [u8]) {
    let u32_at =
        |b: &[u8], i: usize| b.get(i..i + 4).map(|s| u32::from_le_bytes(s.try_into().expect("4 bytes")) as usize);
    let u64_at = |b: &[u8], i: usize| {
        b.get(i..i + 8).and_then(|s| usize::try_from(u64::from_le_bytes(s.try_into().expect("8 bytes"))).ok())
    };
    let Some(h) = u32_at(b, 12).filter(|&h| (268..=b.len()).contains(&h)) else { return };
    if let (Some(dir), Some(data)) = (u64_at(b, 48), u64_at(b, 56))
        && dir <= data
        && data <= b.len()
        && (data - dir) % DIR_ENTRY == 0
    {
        for e in (dir..data).step_by(DIR_ENTRY) {
            let (Some(off), Some(len)) = (u64_at(b, e + 8), u32_at(b, e + 16)) else { continue };
            if off.checked_add(len).is_some_and(|end| end <= b.len()) {
                let crc = crc32fast::hash(&b[off..off + len]);
                b[e + 24..e + 28].copy_from_slice(&crc.to_le_bytes());
            }
        }
        let crc = crc32fast::hash(&b[dir..data]);
        b[64..68].copy_from_slice(&crc.to_le_bytes());
    }
    let crc = crc32fast::hash(&b[..h - 4]);
    b[h - 4..h].copy_from_slice(&crc.to_le_bytes());
}

/// The cell coordinates of a directory key (`None` for a key with bits above bit 62).
#[inline]
pub fn key_cell(key: u64) -> Option<[i32; 3]> {
    if key >> 63 != 0 {
        return None;
    }
    let m = (1u64 << 21) - 1;
    let u = |v: u64| (v as i64 - KEY_BIAS) as i32;
    Some([u(key & m), u((key >> 21) & m), u(key >> 42)])
}

/// Appends `x` as an unsigned LEB128 varint.
#[inline]
pub(crate) fn put_varint(out: &mut Vec<u8>, mut x: u64) {
    while x >= 0x80 {
        out.push((x as u8) | 0x80);
        x >>= 7;
    }
    out.push(x as u8);
}

/// Reads an unsigned LEB128 varint at `*pos`, advancing it. `None` if the bytes end first, the
/// varint is longer than 10 bytes or the value exceeds 64 bits.
#[inline(always)]
pub(crate) fn get_varint(buf: &[u8], pos: &mut usize) -> Option<u64> {
    let mut x = 0u64;
    let mut shift = 0u32;
    loop {
        let b = *buf.get(*pos)?;
        *pos += 1;
        if shift == 63 && b > 1 {
            return None;
        }
        x |= ((b & 0x7f) as u64) << shift;
        if b < 0x80 {
            return Some(x);
        }
        shift += 7;
        if shift > 63 {
            return None;
        }
    }
}

/// Everything the header says.
#[derive(Clone, Debug, PartialEq)]
pub struct MapHeader {
    /// The format version.
    pub version: u32,
    /// The length of the header in bytes, its checksum included.
    pub header_len: u32,
    /// The [`Model::fingerprint`](ikseed_kinematics::Model::fingerprint) of the robot the map
    /// was built for.
    pub fingerprint: u64,
    /// The number of samples (the product of the grid counts).
    pub samples: u64,
    /// The number of non-empty cells (directory entries).
    pub cells: u64,
    /// The file's length in bytes.
    pub file_len: u64,
    /// The offset of the cell directory (the header's length).
    pub directory_offset: u64,
    /// The offset of the first cell block (the directory's end).
    pub data_offset: u64,
    /// The CRC-32 of the directory's bytes.
    pub directory_crc: u32,
    /// The block codec ([`CODEC_VARINT_RUNS`]).
    pub codec: u32,
    /// The edge of a cell (m).
    pub cell_size: f64,
    /// Sub-cells per axis in each cell.
    pub subdivisions: u32,
    /// The number of head joints of the centre tables.
    pub head_joints: u32,
    /// The smallest wrist-centre coordinates over all samples (arm-base frame, m).
    pub bounds_min: DVec3,
    /// The largest wrist-centre coordinates over all samples.
    pub bounds_max: DVec3,
    /// The lower-arm link's pose in the last sampled joint's child frame.
    pub tail: DAffine3,
    /// The wrist centre in the lower-arm link frame.
    pub centre: DVec3,
    /// The sampled joints, their kinematics and grids, in chain order.
    pub joints: Vec<JointSpec>,
    /// The robot's name (from its URDF).
    pub robot: String,
    /// The arm description, as a TOML `[[arm]]` table.
    pub arm_toml: String,
}

fn put_f64s(out: &mut Vec<u8>, xs: &[f64]) {
    for x in xs {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn affine_f64s(a: &DAffine3) -> [f64; 12] {
    let m = a.matrix3.to_cols_array();
    let t = a.translation;
    [m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], t.x, t.y, t.z]
}

/// The largest offset a map's transforms, centre and bounds may hold (m): an arm is metres long,
/// and beyond this the arithmetic of queries loses its precision.
pub const MAX_OFFSET: f64 = 1e6;

/// Whether a transform is rigid (an orthonormal rotation, to 1e-9) with a translation within
/// [`MAX_OFFSET`].
fn rigid(a: &DAffine3) -> bool {
    let m = a.matrix3;
    let ortho =
        (m.transpose() * m - ikseed_kinematics::glam::DMat3::IDENTITY).to_cols_array().iter().all(|x| x.abs() < 1e-9);
    ortho && m.determinant() > 0.0 && a.translation.abs().max_element() <= MAX_OFFSET
}

impl MapHeader {
    /// The encoded header (its length is `header_len`; the offsets must already be set).
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.header_len as usize);
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&self.version.to_le_bytes());
        out.extend_from_slice(&self.header_len.to_le_bytes());
        for x in [self.fingerprint, self.samples, self.cells, self.file_len, self.directory_offset, self.data_offset] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.extend_from_slice(&self.directory_crc.to_le_bytes());
        out.extend_from_slice(&self.codec.to_le_bytes());
        out.extend_from_slice(&self.cell_size.to_le_bytes());
        out.extend_from_slice(&self.subdivisions.to_le_bytes());
        out.extend_from_slice(&(self.joints.len() as u32).to_le_bytes());
        out.extend_from_slice(&self.head_joints.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        put_f64s(&mut out, &self.bounds_min.to_array());
        put_f64s(&mut out, &self.bounds_max.to_array());
        put_f64s(&mut out, &affine_f64s(&self.tail));
        put_f64s(&mut out, &self.centre.to_array());
        debug_assert_eq!(out.len(), FIXED_HEADER);
        for j in &self.joints {
            out.extend_from_slice(&(j.name.len() as u16).to_le_bytes());
            out.extend_from_slice(j.name.as_bytes());
            out.push(match j.kind {
                ArmJointKind::Revolute => 0,
                ArmJointKind::Prismatic => 1,
            });
            out.push(0);
            put_f64s(&mut out, &[j.grid.lower, j.grid.upper]);
            out.extend_from_slice(&j.grid.count.to_le_bytes());
            put_f64s(&mut out, &affine_f64s(&j.pre));
            put_f64s(&mut out, &j.axis.to_array());
        }
        for s in [&self.robot, &self.arm_toml] {
            out.extend_from_slice(&(s.len() as u32).to_le_bytes());
            out.extend_from_slice(s.as_bytes());
        }
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// The map's kind: the completion of the arm description it embeds (its `completion` key;
    /// none is the spherical wrist). A pose map's samples cover every arm joint up to the hand,
    /// indexed by a point of the hand. Errors when the description does not parse (a kind this
    /// reader does not know, among others).
    pub fn completion_kind(&self) -> Result<crate::CompletionKind, MapError> {
        crate::arm::ArmDescription::from_toml(&self.arm_toml).map(|d| d.completion).map_err(|e| MapError::Invalid {
            section: Section::Header,
            cell: None,
            message: format!("the arm description does not parse: {e}"),
        })
    }

    /// The length [`MapHeader::encode`] produces for these joints and strings.
    pub fn encoded_len(joints: &[JointSpec], robot: &str, arm_toml: &str) -> usize {
        FIXED_HEADER
            + joints.iter().map(|j| 2 + j.name.len() + 2 + 16 + 4 + 96 + 24).sum::<usize>()
            + 8
            + robot.len()
            + arm_toml.len()
            + 4
    }

    /// Reads and validates the header at the start of `buf` (the whole file).
    pub fn decode(buf: &[u8]) -> Result<MapHeader, MapError> {
        let len = buf.len() as u64;
        let truncated = |needed: u64| MapError::Truncated { section: Section::Header, needed, len };
        let invalid = |message: String| MapError::Invalid { section: Section::Header, cell: None, message };
        if buf.len() < MAGIC.len() {
            return Err(truncated(16));
        }
        if buf[..8] != MAGIC {
            return Err(MapError::BadMagic);
        }
        let mut r = Reader { buf, pos: 8, end: buf.len() };
        let version = r.u32().ok_or_else(|| truncated(16))?;
        if version != VERSION {
            return Err(MapError::UnsupportedVersion { found: version, supported: VERSION });
        }
        let header_len = r.u32().ok_or_else(|| truncated(16))?;
        if header_len > MAX_HEADER || (header_len as usize) < FIXED_HEADER + 4 {
            return Err(invalid(format!("header length {header_len} is out of range")));
        }
        if (header_len as u64) > len {
            return Err(truncated(header_len as u64));
        }
        let h = header_len as usize;
        let stored = u32::from_le_bytes(buf[h - 4..h].try_into().expect("4 bytes"));
        if crc32fast::hash(&buf[..h - 4]) != stored {
            return Err(MapError::Checksum { section: Section::Header, cell: None });
        }
        // From here on the bytes are the writer's: structural errors are invalid values.
        let mut r = Reader { buf, pos: 16, end: h - 4 };
        let short = || invalid("a field runs past the header's end".into());
        let fingerprint = r.u64().ok_or_else(short)?;
        let samples = r.u64().ok_or_else(short)?;
        let cells = r.u64().ok_or_else(short)?;
        let file_len = r.u64().ok_or_else(short)?;
        let directory_offset = r.u64().ok_or_else(short)?;
        let data_offset = r.u64().ok_or_else(short)?;
        let directory_crc = r.u32().ok_or_else(short)?;
        let codec = r.u32().ok_or_else(short)?;
        let cell_size = r.f64().ok_or_else(short)?;
        let subdivisions = r.u32().ok_or_else(short)?;
        let n = r.u32().ok_or_else(short)?;
        let head_joints = r.u32().ok_or_else(short)?;
        let _reserved = r.u32().ok_or_else(short)?;
        let bounds_min = r.vec3().ok_or_else(short)?;
        let bounds_max = r.vec3().ok_or_else(short)?;
        let tail = r.affine().ok_or_else(short)?;
        let centre = r.vec3().ok_or_else(short)?;
        if n == 0 || n as usize > MAX_ARM_JOINTS {
            return Err(invalid(format!("{n} sampled joints (1 to {MAX_ARM_JOINTS} allowed)")));
        }
        let mut joints = Vec::with_capacity(n as usize);
        for k in 0..n {
            let name_len = r.u16().ok_or_else(short)? as usize;
            let name = r.str(name_len).ok_or_else(|| invalid(format!("joint {k}: the name is not UTF-8")))?;
            let kind = match r.u8().ok_or_else(short)? {
                0 => ArmJointKind::Revolute,
                1 => ArmJointKind::Prismatic,
                x => return Err(invalid(format!("joint '{name}': unknown kind {x}"))),
            };
            let _reserved = r.u8().ok_or_else(short)?;
            let lower = r.f64().ok_or_else(short)?;
            let upper = r.f64().ok_or_else(short)?;
            let count = r.u32().ok_or_else(short)?;
            let pre = r.affine().ok_or_else(short)?;
            let axis = r.vec3().ok_or_else(short)?;
            let grid_ok = lower.is_finite()
                && upper.is_finite()
                && lower <= upper
                && count >= 1
                && (count == 1) == (lower == upper);
            if !grid_ok {
                return Err(invalid(format!("joint '{name}': grid [{lower}, {upper}] with {count} points")));
            }
            if !(axis.is_finite() && (axis.length() - 1.0).abs() < 1e-9 && pre.is_finite()) {
                return Err(invalid(format!("joint '{name}': the axis or origin is not finite or not unit")));
            }
            if !rigid(&pre) {
                return Err(invalid(format!(
                    "joint '{name}': the origin is not a rigid transform within {MAX_OFFSET} m"
                )));
            }
            joints.push(JointSpec { name, kind, grid: JointGrid { lower, upper, count }, pre, axis });
        }
        let robot_len = r.u32().ok_or_else(short)? as usize;
        let robot = r.str(robot_len).ok_or_else(|| invalid("the robot name is cut short or not UTF-8".into()))?;
        let arm_len = r.u32().ok_or_else(short)? as usize;
        let arm_toml = r.str(arm_len).ok_or_else(|| invalid("the arm description is cut short or not UTF-8".into()))?;
        if r.pos != r.end {
            return Err(invalid(format!("{} unused bytes before the header checksum", r.end - r.pos)));
        }
        let total =
            joints.iter().try_fold(1u64, |p, j| p.checked_mul(j.grid.count as u64).filter(|&t| t <= MAX_SAMPLES));
        if total != Some(samples) {
            return Err(invalid(format!("{samples} samples, but the grids multiply to {total:?}")));
        }
        if codec != CODEC_VARINT_RUNS {
            return Err(invalid(format!("unknown block codec {codec}")));
        }
        if !((MIN_CELL..=MAX_CELL).contains(&cell_size) && (1..=MAX_SUBDIVISIONS).contains(&subdivisions)) {
            return Err(invalid(format!("cell size {cell_size} m with {subdivisions} sub-cells per axis")));
        }
        if !(tail.is_finite() && centre.is_finite() && bounds_min.is_finite() && bounds_max.is_finite()) {
            return Err(invalid("the tail, centre or bounds are not finite".into()));
        }
        let within = |v: DVec3| v.abs().max_element() <= MAX_OFFSET;
        if !(rigid(&tail) && within(centre) && within(bounds_min) && within(bounds_max)) {
            return Err(invalid(format!(
                "the tail is not a rigid transform, or the centre or bounds lie beyond {MAX_OFFSET} m"
            )));
        }
        let dir_len = cells.checked_mul(DIR_ENTRY as u64);
        if directory_offset != header_len as u64
            || dir_len.and_then(|d| d.checked_add(directory_offset)) != Some(data_offset)
        {
            return Err(invalid(format!(
                "the directory ({cells} cells at offset {directory_offset}) does not end at the data offset {data_offset}"
            )));
        }
        if cells > samples || file_len < data_offset {
            return Err(invalid(format!("{cells} cells for {samples} samples in {file_len} bytes")));
        }
        Ok(MapHeader {
            version,
            header_len,
            fingerprint,
            samples,
            cells,
            file_len,
            directory_offset,
            data_offset,
            directory_crc,
            codec,
            cell_size,
            subdivisions,
            head_joints,
            bounds_min,
            bounds_max,
            tail,
            centre,
            joints,
            robot,
            arm_toml,
        })
    }
}

/// One entry of the cell directory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DirEntry {
    /// The cell key ([`cell_key`]).
    pub key: u64,
    /// The block's offset from the start of the file.
    pub offset: u64,
    /// The block's length in bytes.
    pub len: u32,
    /// The number of samples in the cell.
    pub count: u32,
    /// The CRC-32 of the block's bytes.
    pub crc: u32,
}

impl DirEntry {
    /// Appends the 32-byte encoding.
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.key.to_le_bytes());
        out.extend_from_slice(&self.offset.to_le_bytes());
        out.extend_from_slice(&self.len.to_le_bytes());
        out.extend_from_slice(&self.count.to_le_bytes());
        out.extend_from_slice(&self.crc.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
    }

    /// Decodes 32 bytes (`None` unless `b` has exactly 32).
    pub fn decode(b: &[u8]) -> Option<DirEntry> {
        let b: &[u8; DIR_ENTRY] = b.try_into().ok()?;
        let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().expect("8 bytes"));
        let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().expect("4 bytes"));
        Some(DirEntry { key: u64_at(0), offset: u64_at(8), len: u32_at(16), count: u32_at(20), crc: u32_at(24) })
    }
}

/// A bounds-checked little-endian reader over `buf[pos..end]`.
struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    end: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Option<&[u8]> {
        let stop = self.pos.checked_add(n).filter(|&s| s <= self.end)?;
        let s = self.buf.get(self.pos..stop)?;
        self.pos = stop;
        Some(s)
    }
    fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|b| b[0])
    }
    fn u16(&mut self) -> Option<u16> {
        self.take(2).map(|b| u16::from_le_bytes(b.try_into().expect("2 bytes")))
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
    }
    fn u64(&mut self) -> Option<u64> {
        self.take(8).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }
    fn f64(&mut self) -> Option<f64> {
        self.u64().map(f64::from_bits)
    }
    fn vec3(&mut self) -> Option<DVec3> {
        Some(DVec3::new(self.f64()?, self.f64()?, self.f64()?))
    }
    fn affine(&mut self) -> Option<DAffine3> {
        let mut m = [0.0; 9];
        for x in &mut m {
            *x = self.f64()?;
        }
        let t = self.vec3()?;
        Some(DAffine3::from_mat3_translation(DMat3::from_cols_array(&m), t))
    }
    fn str(&mut self, n: usize) -> Option<String> {
        self.take(n).and_then(|b| std::str::from_utf8(b).ok()).map(str::to_string)
    }
}
