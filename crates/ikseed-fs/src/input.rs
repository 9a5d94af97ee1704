//! Reading input files: regular files only, opened without blocking, within a stated size.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// The largest text input ikseed reads whole (URDF, SRDF, scenario, arms and environment files,
/// joint and target CSVs, meshes): 256 MiB. The largest real robot descriptions are a few MB.
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// What a path that is not a regular file is, in words (`None` for a regular file).
fn kind_of(meta: &std::fs::Metadata) -> Option<&'static str> {
    let ft = meta.file_type();
    if ft.is_file() {
        return None;
    }
    if ft.is_dir() {
        return Some("a folder");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return Some("a named pipe (FIFO)");
        }
        if ft.is_socket() {
            return Some("a socket");
        }
        if ft.is_char_device() || ft.is_block_device() {
            return Some("a device");
        }
    }
    Some("not a regular file")
}

fn not_regular(what: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, format!("it is {what}, not a regular file"))
}

/// Opens a file for reading, refusing anything that is not a regular file (a folder, a FIFO, a
/// socket, a device) before it could block: a FIFO with no writer would make a plain
/// `File::open` wait forever.
///
/// The path's type is checked first (without opening it); on Unix the file is then opened with
/// `O_NONBLOCK` and checked again, so that a FIFO put in its place in between still cannot block.
/// Regular files ignore `O_NONBLOCK`, so reading and memory-mapping the returned file behave as
/// usual.
///
/// ```
/// let dir = tempfile::tempdir()?;
/// let e = ikseed_fs::open_regular(dir.path()).unwrap_err();
/// assert_eq!(e.to_string(), "it is a folder, not a regular file");
/// # Ok::<(), std::io::Error>(())
/// ```
pub fn open_regular(path: &Path) -> io::Result<File> {
    if let Some(what) = kind_of(&std::fs::metadata(path)?) {
        return Err(not_regular(what));
    }
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path)?;
    if let Some(what) = kind_of(&file.metadata()?) {
        return Err(not_regular(what));
    }
    Ok(file)
}

/// Reads a whole regular file of at most `limit` bytes (see [`open_regular`]). A larger file is an
/// error that states the limit, found before it is read.
pub fn read_bytes_limited(path: &Path, limit: u64) -> io::Result<Vec<u8>> {
    let file = open_regular(path)?;
    let len = file.metadata()?.len();
    let too_large = |len: u64| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("the file is {len} bytes, more than the {limit} bytes ikseed reads (see docs/limits.md)"),
        )
    };
    if len > limit {
        return Err(too_large(len));
    }
    let mut bytes = Vec::with_capacity(len as usize);
    // The file may grow while it is read: never read past the limit.
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// Reads a whole regular file of at most [`MAX_INPUT_BYTES`] bytes.
pub fn read_bytes(path: &Path) -> io::Result<Vec<u8>> {
    read_bytes_limited(path, MAX_INPUT_BYTES)
}

/// Reads a whole regular UTF-8 text file of at most [`MAX_INPUT_BYTES`] bytes. Invalid UTF-8 is an
/// error that gives the byte offset of the first bad byte.
pub fn read_text(path: &Path) -> io::Result<String> {
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes).map_err(|e| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("the file is not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regular_files_read_and_others_are_refused_by_kind() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        std::fs::write(&p, "hello").unwrap();
        assert_eq!(read_text(&p).unwrap(), "hello");
        assert_eq!(read_bytes_limited(&p, 5).unwrap(), b"hello");
        let e = read_bytes_limited(&p, 4).unwrap_err().to_string();
        assert!(e.contains("5 bytes") && e.contains("4 bytes"), "{e}");
        let e = read_text(dir.path()).unwrap_err().to_string();
        assert_eq!(e, "it is a folder, not a regular file");
        std::fs::write(&p, [b'a', 0xff, b'b']).unwrap();
        let e = read_text(&p).unwrap_err().to_string();
        assert!(e.contains("offset 1"), "{e}");
        assert_eq!(read_text(&dir.path().join("missing")).unwrap_err().kind(), io::ErrorKind::NotFound);
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_without_a_writer_is_refused_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        // On a thread, so that the test fails (instead of hanging) if opening blocks.
        let (tx, rx) = std::sync::mpsc::channel();
        let f = fifo.clone();
        std::thread::spawn(move || tx.send(read_text(&f).map_err(|e| e.to_string())).unwrap());
        let got = rx.recv_timeout(std::time::Duration::from_secs(10)).expect("opening a FIFO blocked");
        assert_eq!(got.unwrap_err(), "it is a named pipe (FIFO), not a regular file");
        // A symbolic link to it is refused the same way.
        let link = dir.path().join("link");
        std::os::unix::fs::symlink(&fifo, &link).unwrap();
        assert!(open_regular(&link).unwrap_err().to_string().contains("FIFO"));
        // So is a device.
        assert!(open_regular(Path::new("/dev/null")).unwrap_err().to_string().contains("device"));
    }
}
