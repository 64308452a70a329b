//! Reading files that come from outside (a lab's recordings, logs, configuration): regular
//! files only, never more bytes than the caller allows.

use std::fs::File;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// Opens a file from outside for reading only when it is a regular file: a FIFO would block
/// the open (and the read) forever, a device such as /dev/zero never ends. The type is checked
/// before the open (which does not block: `O_NONBLOCK`) and again on the open file, so a file
/// swapped between the two is caught too.
pub fn open_regular(path: &Path) -> anyhow::Result<File> {
    use anyhow::Context;
    use std::os::unix::fs::FileTypeExt;
    let not_regular = |kind: std::fs::FileType| {
        let what = if kind.is_dir() {
            "a folder"
        } else if kind.is_fifo() {
            "a FIFO"
        } else if kind.is_char_device() || kind.is_block_device() {
            "a device"
        } else if kind.is_socket() {
            "a socket"
        } else {
            "not a regular file"
        };
        anyhow::anyhow!("{}: {what}, not a regular file: not read", path.display())
    };
    let meta = std::fs::metadata(path).with_context(|| format!("reading {}", path.display()))?;
    if !meta.is_file() {
        return Err(not_regular(meta.file_type()));
    }
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .with_context(|| format!("reading {}", path.display()))?;
    let meta = file.metadata().with_context(|| format!("reading {}", path.display()))?;
    if !meta.is_file() {
        return Err(not_regular(meta.file_type()));
    }
    Ok(file)
}

/// A regular file's bytes, refused past `max_bytes` (however it grows while being read).
pub fn read_regular(path: &Path, max_bytes: u64) -> anyhow::Result<Vec<u8>> {
    use anyhow::Context;
    use std::io::Read;
    let file = open_regular(path)?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    if len > max_bytes {
        anyhow::bail!("{}: {len} bytes, more than the {max_bytes} this file may have", path.display());
    }
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(max_bytes + 1).read_to_end(&mut bytes).with_context(|| format!("reading {}", path.display()))?;
    if bytes.len() as u64 > max_bytes {
        anyhow::bail!("{}: more than the {max_bytes} bytes this file may have", path.display());
    }
    Ok(bytes)
}

/// [`read_regular`] as UTF-8 text.
pub fn read_regular_text(path: &Path, max_bytes: u64) -> anyhow::Result<String> {
    String::from_utf8(read_regular(path, max_bytes)?)
        .map_err(|e| anyhow::anyhow!("{}: not UTF-8 text (byte {})", path.display(), e.utf8_error().valid_up_to()))
}

/// For the tests: `rel` inside the lab's shared data folder (`$ORTHOTACT_SHARED_DATA`, else
/// `../shared/data` beside the checkout), or `None` with a `skipped:` line when it is absent.
/// Under `CI=true` an absent folder fails the test instead: CI runs with the data beside its
/// clone, so the MATLAB and scikit-learn references must run there, not pass by skipping.
#[doc(hidden)]
pub fn shared_data(rel: &str) -> Option<std::path::PathBuf> {
    let root = std::env::var_os("ORTHOTACT_SHARED_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    let path = root.join(rel);
    if path.exists() {
        return Some(path);
    }
    assert!(
        std::env::var("CI").map_or(true, |v| v != "true"),
        "{} is absent under CI=true: the reference tests may not skip there (set ORTHOTACT_SHARED_DATA)",
        path.display()
    );
    eprintln!("skipped: {} is absent (the lab's shared data folder)", path.display());
    None
}
