//! Writing the map file: staged beside its target ([`AtomicFile`]), header and directory
//! placeholders, each group's filled cells appended in key order, then the real header and
//! directory, and the rename over the target.

use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::atomic::AtomicU64;

use ikseed_fs::StagedFile;

use crate::error::BuildError;
use crate::format::{CODEC_VARINT_RUNS, DIR_ENTRY, DirEntry, MapHeader, VERSION};

use super::fill::{Fill, SUB_SHIFT};
use super::plan::{Layout, Plan};
use super::{BuildReport, BuildStage, MapBuilder};

impl MapBuilder {
    /// Steps 3 and 4 of [`MapBuilder::build`]: fills and encodes the cells group by group and
    /// writes the file. `report(stage, done, heads)` counts `heads` more heads swept.
    pub(super) fn write(
        &self,
        path: &Path,
        plan: &Plan,
        layout: &Layout,
        report: &(dyn Fn(BuildStage, &AtomicU64, u64) + Sync),
    ) -> Result<BuildReport, BuildError> {
        let kin = &self.kin;
        let total = kin.num_samples();
        let Layout { counts, bounds: (lo, hi), cells, groups, group_of, local_of } = layout;
        let nc = cells.len();
        // The file: header and directory placeholders, blocks, then the real header and directory.
        let header_len = MapHeader::encoded_len(kin.joints(), &self.robot, &self.arm_toml);
        let data_offset = (header_len + nc * DIR_ENTRY) as u64;
        let mut out = AtomicFile::create(path)?;
        let io = |e: std::io::Error| BuildError::Io { path: path.to_path_buf(), error: e };
        out.writer.write_all(&vec![0u8; data_offset as usize]).map_err(io)?;
        let mut directory: Vec<DirEntry> = Vec::with_capacity(nc);
        let mut offset = data_offset;
        let mut largest_buffer = 0u64;
        for (g, &(c0, c1, n)) in groups.iter().enumerate() {
            // 3 and 4. Re-sweep the group's samples into place, then encode its cells
            // (`Fill::encode`), with four bytes per sample when the linear index and the
            // sub-cell fit in 32 bits, else eight.
            let stage = BuildStage::Fill { group: g, groups: groups.len() };
            largest_buffer = largest_buffer.max(n * plan.slot_bytes);
            let done = AtomicU64::new(0);
            let fill = Fill {
                kin,
                tails: &plan.tails,
                grid: &plan.grid,
                blocks: &plan.blocks,
                counts,
                cells: &cells[c0..c1],
                group_of,
                local_of,
                group: g as u32,
                samples: n as usize,
                s3: plan.s3,
                report: &|heads| report(stage, &done, heads),
            };
            let encoded =
                if plan.narrow { fill.encode::<u32>(32 - plan.sub_bits) } else { fill.encode::<u64>(SUB_SHIFT) };
            for (k, block) in encoded.into_iter().enumerate() {
                let (key, c, count, _) = cells[c0 + k];
                let len = u32::try_from(block.len()).map_err(|_| {
                    let [x, y, z] = c.map(|v| v as i32);
                    BuildError::CellTooLarge { x, y, z, what: "a block of more than 4 GiB" }
                })?;
                directory.push(DirEntry { key, offset, len, count: count as u32, crc: crc32fast::hash(&block) });
                out.writer.write_all(&block).map_err(io)?;
                offset += block.len() as u64;
            }
        }
        let mut dir_bytes = Vec::with_capacity(nc * DIR_ENTRY);
        for e in &directory {
            e.encode(&mut dir_bytes);
        }
        let header = MapHeader {
            version: VERSION,
            header_len: header_len as u32,
            fingerprint: self.fingerprint,
            samples: total,
            cells: nc as u64,
            file_len: offset,
            directory_offset: header_len as u64,
            data_offset,
            directory_crc: crc32fast::hash(&dir_bytes),
            codec: CODEC_VARINT_RUNS,
            cell_size: self.options.cell_size,
            subdivisions: self.options.subdivisions,
            head_joints: self.head_joints,
            bounds_min: *lo,
            bounds_max: *hi,
            tail: self.tail,
            centre: self.centre,
            joints: kin.joints().to_vec(),
            robot: self.robot.clone(),
            arm_toml: self.arm_toml.clone(),
        };
        let head_bytes = header.encode();
        debug_assert_eq!(head_bytes.len(), header_len);
        out.finish(&head_bytes, &dir_bytes).map_err(io)?;
        Ok(BuildReport {
            path: path.to_path_buf(),
            samples: total,
            cells: nc as u64,
            file_len: offset,
            groups: groups.len(),
            largest_buffer,
        })
    }
}

/// The map file being written: a [`StagedFile`] (a temporary beside the target, removed if the
/// build fails; the temporaries of killed builds are removed when the next one starts) behind a
/// large buffer, renamed over the target when finished.
struct AtomicFile {
    writer: BufWriter<StagedFile>,
}

impl AtomicFile {
    fn create(path: &Path) -> Result<AtomicFile, BuildError> {
        let staged = StagedFile::create(path).map_err(|e| BuildError::Io { path: e.path, error: e.error })?;
        Ok(AtomicFile { writer: BufWriter::with_capacity(1 << 20, staged) })
    }

    fn finish(self, header: &[u8], directory: &[u8]) -> std::io::Result<()> {
        let mut staged = self.writer.into_inner().map_err(|e| e.into_error())?;
        let f = staged.file();
        f.seek(SeekFrom::Start(0))?;
        f.write_all(header)?;
        f.write_all(directory)?;
        staged.persist().map_err(|e| e.error)
    }
}
