//! Output files written atomically, bounded reads, and the error for bad input files.
//!
//! Every output goes to a temporary file in the destination's own directory, is flushed
//! and synced, and is then renamed over the destination, so an interrupted or failed run
//! never leaves a truncated file behind; no output replaces a secret key. Every input is
//! checked before it is read: a regular file, within its size limit
//! ([`crate::io::budget`]). Several outputs written as one are an
//! [`OutputSet`](crate::io::output_set::OutputSet).

use std::fmt;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use crate::io::budget::{MAX_CSV_BYTES, MAX_TEXT_BYTES};

/// A problem with an input file: which file, which line (1-based, when known) and what.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct InputError {
    /// The file that was read.
    pub file: PathBuf,
    /// The 1-based line of the problem, if it is tied to one.
    pub line: Option<u64>,
    /// What is wrong, with expected versus found where that helps.
    pub problem: String,
}

impl InputError {
    /// An error in `file` at `line` (1-based).
    pub fn at(file: &Path, line: u64, problem: impl Into<String>) -> InputError {
        InputError {
            file: file.to_path_buf(),
            line: Some(line),
            problem: problem.into(),
        }
    }

    /// An error about `file` as a whole.
    pub fn whole(file: &Path, problem: impl Into<String>) -> InputError {
        InputError {
            file: file.to_path_buf(),
            line: None,
            problem: problem.into(),
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: {}", self.file.display(), line, self.problem),
            None => write!(f, "{}: {}", self.file.display(), self.problem),
        }
    }
}

/// A temporary file beside `path` (in its directory, created if missing), for a write that
/// is renamed over `path` once complete. It is created with mode 0666 less the umask, as
/// any file a program creates, so outputs get the same permissions however they are
/// written. Refused when `path` is a secret key, which no output replaces.
pub fn temp_file_beside(path: &Path) -> io::Result<tempfile::NamedTempFile> {
    refuse_secret_key(path)?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir)?;
    let mut builder = tempfile::Builder::new();
    builder.prefix(".hwirl-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // Passed to open(2), which applies the umask (tempfile's default is 0600).
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    builder.tempfile_in(&dir)
}

/// Write `path` atomically: `fill` writes into a temporary file in the same directory,
/// which is synced and renamed over `path` only if `fill` succeeds. Missing parent
/// directories are created. A secret key is never overwritten.
pub fn write_atomically<F>(path: &Path, fill: F) -> io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let mut tmp = temp_file_beside(path)?;
    {
        let mut w = io::BufWriter::new(tmp.as_file_mut());
        fill(&mut w)?;
        w.flush()?;
    }
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// Write `value` to `path` as pretty-printed JSON, atomically: a value that does not
/// serialize is an error and leaves `path` as it was (never an empty or partial file).
pub(crate) fn write_json_atomically<T: serde::Serialize + ?Sized>(
    path: &Path,
    value: &T,
) -> io::Result<()> {
    write_atomically(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value)?;
        Ok(())
    })
}

/// Write `bytes` to `path` atomically.
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomically(path, |w| w.write_all(bytes))
}

/// Whether `path` is a secret key file: a regular file whose first line is a key label
/// (`ed25519-secret-key ...`, `-----BEGIN ... PRIVATE KEY-----`).
pub fn is_secret_key(path: &Path) -> bool {
    use std::io::Read;
    if !std::fs::metadata(path).is_ok_and(|m| m.is_file()) {
        return false;
    }
    let mut head = [0u8; 64];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .unwrap_or(0);
    let first = String::from_utf8_lossy(&head[..n]);
    let first = first.lines().next().unwrap_or("");
    first.starts_with("ed25519-secret-key") || first.contains("PRIVATE KEY-----")
}

/// Refuse to write over a secret key: an output written there would destroy it.
pub(crate) fn refuse_secret_key(path: &Path) -> io::Result<()> {
    if is_secret_key(path) {
        return Err(io::Error::new(
            io::ErrorKind::AlreadyExists,
            "a secret key is there; refusing to overwrite it",
        ));
    }
    Ok(())
}

/// Read a whole file of at most `limit` bytes, naming it in the error. The file is
/// opened first and then checked through the open handle, so the file checked is the file
/// read (a path swapped between a check and an open cannot slip a FIFO or a larger file
/// in): a folder, a FIFO or a device (`/dev/zero`) is refused without reading from it, and
/// so is a file larger than `limit`; a file that grows while it is read is cut off at
/// `limit + 1` bytes and refused.
pub fn read_bounded(path: &Path, limit: u64) -> Result<Vec<u8>, InputError> {
    use std::io::Read;
    let cannot = |e: io::Error| InputError::whole(path, format!("cannot read: {}", e));
    let file = open_to_read(path).map_err(|e| match std::fs::metadata(path) {
        // A socket cannot be opened at all: say what it is.
        Ok(meta) if !meta.is_file() && !meta.is_dir() => InputError::whole(
            path,
            format!(
                "cannot read: {}, not a regular file",
                kind_of_special(&meta)
            ),
        ),
        _ => cannot(e),
    })?;
    let meta = file.metadata().map_err(cannot)?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a folder"
        } else {
            kind_of_special(&meta)
        };
        return Err(InputError::whole(
            path,
            format!("cannot read: {what}, not a regular file"),
        ));
    }
    let too_big = |size: u64| {
        InputError::whole(
            path,
            format!("{size} bytes is more than the limit of {limit} bytes for this file"),
        )
    };
    if meta.len() > limit {
        return Err(too_big(meta.len()));
    }
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > limit {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// Open `path` for reading without blocking on it: a FIFO with no writer would block a
/// plain open until one comes (`O_NONBLOCK`, which changes nothing for a regular file).
fn open_to_read(path: &Path) -> io::Result<std::fs::File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32);
    }
    options.open(path)
}

/// What a special file is, for a message.
fn kind_of_special(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    let _ = meta;
    "a special file"
}

/// Read a text file of at most `limit` bytes (UTF-8, without a byte-order mark), naming it
/// in the error.
pub fn read_text(path: &Path, limit: u64) -> Result<String, InputError> {
    let bytes = read_bounded(path, limit)?;
    if bytes.starts_with(b"\xef\xbb\xbf") {
        return Err(InputError::at(
            path,
            1,
            "starts with a byte-order mark (U+FEFF); save it as UTF-8 without one",
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() as u64 + 1;
        InputError::at(
            path,
            line,
            format!("not UTF-8 text (byte {at} is not UTF-8: a binary file?)"),
        )
    })
}

/// Read a small text file (a key: at most [`MAX_TEXT_BYTES`] bytes), naming it in the
/// error.
pub fn read_to_string(path: &Path) -> Result<String, InputError> {
    read_text(path, MAX_TEXT_BYTES)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("report.csv");
        std::fs::write(&out, "old").unwrap();
        let err = write_atomically(&out, |w| {
            w.write_all(b"half")?;
            Err(io::Error::other("boom"))
        });
        assert!(err.is_err());
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "old");
        let leftovers = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(leftovers, 1, "temporary file left behind");
    }

    /// The process's umask, from `/proc/self/status` (reading it needs no system call
    /// that changes it).
    #[cfg(target_os = "linux")]
    pub(crate) fn umask() -> u32 {
        let status = std::fs::read_to_string("/proc/self/status").unwrap();
        let line = status.lines().find(|l| l.starts_with("Umask:")).unwrap();
        u32::from_str_radix(line["Umask:".len()..].trim(), 8).unwrap()
    }

    #[test]
    fn successful_write_replaces_and_creates_parents() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("a/b/c.txt");
        write_bytes_atomically(&out, b"new").unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"new");
        #[cfg(target_os = "linux")]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&out).unwrap().permissions().mode();
            assert_eq!(
                mode & 0o777,
                0o666 & !umask(),
                "outputs respect the umask, like any file"
            );
        }
    }

    #[test]
    fn bounded_reads_refuse_special_and_oversized_files() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f");
        std::fs::write(&p, "12345").unwrap();
        assert_eq!(read_bounded(&p, 5).unwrap(), b"12345");
        let e = read_bounded(&p, 4).unwrap_err().to_string();
        assert!(
            e.ends_with("5 bytes is more than the limit of 4 bytes for this file"),
            "{e}"
        );
        let e = read_bounded(dir.path(), 4).unwrap_err().to_string();
        assert!(
            e.ends_with("cannot read: a folder, not a regular file"),
            "{e}"
        );
        let e = read_bounded(Path::new("/dev/zero"), 4)
            .unwrap_err()
            .to_string();
        assert!(
            e.ends_with("cannot read: a device, not a regular file"),
            "{e}"
        );
        std::fs::write(&p, b"\xef\xbb\xbfstate\n").unwrap();
        let e = read_text(&p, 100).unwrap_err().to_string();
        assert!(e.contains(":1: starts with a byte-order mark"), "{e}");
        std::fs::write(&p, b"a\nb\xff\n").unwrap();
        let e = read_text(&p, 100).unwrap_err().to_string();
        assert!(e.contains(":2: not UTF-8 text"), "{e}");
    }

    /// Regression: `read_bounded` checked the path's metadata and then opened the path, so
    /// a FIFO renamed over a checked regular file blocked the open forever (no writer).
    /// Now the handle is opened (without blocking) and checked.
    #[cfg(unix)]
    #[test]
    fn a_fifo_swapped_in_after_the_check_is_refused_not_waited_on() {
        use std::sync::atomic::{AtomicBool, Ordering};
        use std::sync::{Arc, mpsc};
        use std::time::Duration;
        let dir = tempfile::tempdir().unwrap();
        let (fifo, plain) = (dir.path().join("fifo"), dir.path().join("plain"));
        let target = dir.path().join("input.csv");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        assert!(made.unwrap().success(), "mkfifo");
        std::fs::write(&plain, "x").unwrap();
        std::fs::hard_link(&plain, &target).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let swapper = {
            let (stop, dir) = (stop.clone(), dir.path().to_path_buf());
            let target = target.clone();
            std::thread::spawn(move || {
                let tmp = dir.join("tmp");
                while !stop.load(Ordering::Relaxed) {
                    for source in [&fifo, &plain] {
                        std::fs::hard_link(source, &tmp).unwrap();
                        std::fs::rename(&tmp, &target).unwrap();
                    }
                }
            })
        };
        let (send, results) = mpsc::channel();
        let reader_stop = stop.clone();
        std::thread::spawn(move || {
            while !reader_stop.load(Ordering::Relaxed) {
                if send.send(read_bounded(&target, 4)).is_err() {
                    break;
                }
            }
        });
        let (mut files, mut fifos) = (0, 0);
        for _ in 0..20_000 {
            match results.recv_timeout(Duration::from_secs(2)) {
                Ok(Ok(bytes)) => {
                    assert_eq!(bytes, b"x");
                    files += 1;
                }
                Ok(Err(e)) => {
                    let e = e.to_string();
                    assert!(
                        e.ends_with("cannot read: a FIFO, not a regular file"),
                        "{e}"
                    );
                    fifos += 1;
                }
                Err(_) => panic!("read_bounded blocked on a FIFO swapped in after its check"),
            }
        }
        stop.store(true, Ordering::Relaxed);
        swapper.join().unwrap();
        assert!(files > 0 && fifos > 0, "{files} files, {fifos} FIFOs read");
    }

    /// Regression: train's and the generic commands' `report.json` were serialized with
    /// `unwrap_or_default()`: a value that did not serialize wrote an empty file.
    #[test]
    fn json_that_does_not_serialize_is_an_error_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let old = dir.path().join("report.json");
        std::fs::write(&old, "old").unwrap();
        // JSON object keys must be strings.
        let bad: std::collections::BTreeMap<(u8, u8), u8> = [((1, 2), 3)].into();
        assert!(write_json_atomically(&old, &bad).is_err());
        assert_eq!(std::fs::read_to_string(&old).unwrap(), "old");
        let new = dir.path().join("new.json");
        assert!(write_json_atomically(&new, &bad).is_err());
        assert!(!new.exists());
        write_json_atomically(&new, &[1, 2]).unwrap();
        assert_eq!(std::fs::read_to_string(&new).unwrap(), "[\n  1,\n  2\n]");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn plain_and_csv_parsing_agree() {
        let texts = [
            "a,b\n1,2\n3,4\n",
            "a , b\n\n\n 1 ,2\n   \n3,\t4 \n",
            "a\n1\n\n \n2\n",
            "a,b\n1,2\n3\n",
            "a,b\n1,2,3\n",
            "\n\na,b\n1,2\n",
            "a,b\n1,\n,2\n",
        ];
        let p = Path::new("x.csv");
        let fields = |f: CsvFile| (f.header, f.text, f.ends);
        for text in texts {
            let plain = CsvFile::parse_plain(p, text);
            let csv = CsvFile::parse_csv(p, text);
            match (plain, csv) {
                (Ok(plain), Ok(csv)) => {
                    // csv 1.4 reports a record after blank lines at the line after the
                    // previous record, the plain path at its own line.
                    if !text.contains("\n\n") && !text.starts_with('\n') {
                        assert_eq!(plain.lines, csv.lines, "{text:?}");
                    }
                    assert_eq!(fields(plain), fields(csv), "{text:?}");
                }
                (plain, csv) => assert_eq!(plain.err(), csv.err(), "{text:?}"),
            }
        }
        // True line numbers after blank lines and with `\r\n` line ends (where csv 1.4
        // also reports each record one line early).
        let lines = |t: &str| CsvFile::parse_plain(p, t).unwrap().lines;
        assert_eq!(lines("a,b\n\n1,2\n\n \n3,4\n"), [3, 6]);
        assert_eq!(lines("a,b\r\n1,2\r\n\r\n3,4"), [2, 4]);
        assert_eq!(
            fields(CsvFile::parse_plain(p, "a,b\r\n1,2\r\n\r\n3,4").unwrap()),
            fields(CsvFile::parse_csv(p, "a,b\n1,2\n\n3,4").unwrap())
        );
        // Quotes take the csv path.
        let f = CsvFile::parse(p, "a,b\n\"1,5\",2\n").unwrap();
        assert_eq!(f.field(0, 0), "1,5");
        assert_eq!(f.rows().next().unwrap().line(), 2);
    }

    #[test]
    fn input_errors_name_file_and_line() {
        let e = InputError::at(Path::new("x.csv"), 3, "expected 2 fields, found 1");
        assert_eq!(e.to_string(), "x.csv:3: expected 2 fields, found 1");
        let e = InputError::whole(Path::new("x.csv"), "empty file");
        assert_eq!(e.to_string(), "x.csv: empty file");
    }
}

/// A CSV file with a header row, read whole, with 1-based line numbers for every record
/// so that errors can point at the line.
///
/// The fields are kept in one buffer (their text, trimmed, back to back, and where each
/// ends) rather than one record per row: a file of millions of rows is then a handful of
/// allocations, not three per row (issue 17: reading 4 million transitions).
#[derive(Debug, Clone)]
pub struct CsvFile {
    path: PathBuf,
    header: Vec<String>,
    /// Every data field's text, trimmed, concatenated.
    text: String,
    /// `ends[i * width + j]`: where field `j` of data row `i` ends in `text` (`u32`: a file
    /// is at most [`MAX_CSV_BYTES`] long, and four bytes a field keep a file of short
    /// fields within the memory budget).
    ends: Vec<u32>,
    /// The 1-based line of each data row.
    lines: Vec<u32>,
}

impl CsvFile {
    /// Read `path`; refuse a missing or empty file, a missing header and ragged rows.
    pub fn read(path: &Path) -> Result<CsvFile, InputError> {
        let text = read_text(path, MAX_CSV_BYTES)?;
        CsvFile::parse(path, &text)
    }

    /// Parse `text` as if read from `path`.
    pub fn parse(path: &Path, text: &str) -> Result<CsvFile, InputError> {
        if text.trim().is_empty() {
            return Err(InputError::whole(
                path,
                "empty file (expected a header row)",
            ));
        }
        // Quotes and lone carriage returns need the csv crate's state machine; the usual
        // file (plain fields, `\n` or `\r\n` line ends) is split directly, three times
        // faster, into the same fields and lines (a test checks the two agree).
        let plain = !text.contains('"')
            && text
                .match_indices('\r')
                .all(|(i, _)| text.as_bytes().get(i + 1) == Some(&b'\n'));
        if plain {
            CsvFile::parse_plain(path, text)
        } else {
            CsvFile::parse_csv(path, text)
        }
    }

    /// Room for the fields and lines of `text`, guessed from its first two lines.
    fn with_capacity(path: &Path, header: Vec<String>, text: &str) -> CsvFile {
        let first = text.lines().take(2).map(|l| l.len() + 1).sum::<usize>();
        let rows = text.len() / first.max(1);
        CsvFile {
            path: path.to_path_buf(),
            text: String::with_capacity(text.len()),
            ends: Vec::with_capacity(rows * header.len()),
            lines: Vec::with_capacity(rows),
            header,
        }
    }

    /// Append a data row of `fields` (untrimmed) at `line`, or refuse a ragged one.
    /// A row of one blank field is a blank line and skipped.
    fn push_row<'t>(
        &mut self,
        line: u64,
        count: usize,
        fields: impl Iterator<Item = &'t str> + Clone,
    ) -> Result<(), InputError> {
        if count == 1 && fields.clone().next().is_some_and(|f| f.trim().is_empty()) {
            return Ok(());
        }
        let width = self.header.len();
        if count != width {
            return Err(InputError::at(
                &self.path,
                line,
                format!(
                    "expected {} fields ({}), found {count}",
                    width,
                    self.header.join(",")
                ),
            ));
        }
        let too_long = || InputError::at(&self.path, line, "too long to index");
        for f in fields {
            self.text.push_str(f.trim());
            self.ends
                .push(u32::try_from(self.text.len()).map_err(|_| too_long())?);
        }
        self.lines
            .push(u32::try_from(line).map_err(|_| too_long())?);
        Ok(())
    }

    /// [`CsvFile::parse`] of a text without quotes or lone `\r`: lines split at `\n` (a
    /// `\r` before it dropped), fields at `,`, empty lines skipped, as csv would.
    fn parse_plain(path: &Path, text: &str) -> Result<CsvFile, InputError> {
        let mut lines = text
            .split('\n')
            .map(|l| l.strip_suffix('\r').unwrap_or(l))
            .zip(1u64..)
            .filter(|(l, _)| !l.is_empty());
        let header = match lines.next() {
            Some((l, _)) => l.split(',').map(|f| f.trim().to_owned()).collect(),
            None => Vec::new(),
        };
        let mut file = CsvFile::with_capacity(path, header, text);
        for (l, line) in lines {
            let count = l.bytes().filter(|&b| b == b',').count() + 1;
            file.push_row(line, count, l.split(','))?;
        }
        Ok(file)
    }

    /// [`CsvFile::parse`] through the csv crate (quoted fields, any line ends).
    fn parse_csv(path: &Path, text: &str) -> Result<CsvFile, InputError> {
        // Fields are trimmed as `str`s (Unicode whitespace, as csv's `StringRecord`
        // trims), so the reader does not trim bytes itself.
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .flexible(true)
            .from_reader(text.as_bytes());
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| InputError::at(path, 1, format!("unreadable header: {e}")))?
            .iter()
            .map(|f| f.trim().to_owned())
            .collect();
        let mut file = CsvFile::with_capacity(path, header, text);
        let mut record = csv::StringRecord::new();
        loop {
            match reader.read_record(&mut record) {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => {
                    let line = e.position().map_or(0, csv::Position::line);
                    return Err(InputError::at(path, line, format!("unreadable row: {e}")));
                }
            }
            let line = record.position().map_or(0, csv::Position::line);
            file.push_row(line, record.len(), record.iter())?;
        }
        Ok(file)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The header's column names.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// Refuse the file unless its header is exactly `expected`.
    pub fn expect_header(&self, expected: &[&str]) -> Result<(), InputError> {
        if self
            .header
            .iter()
            .map(String::as_str)
            .eq(expected.iter().copied())
        {
            Ok(())
        } else {
            Err(InputError::at(
                &self.path,
                1,
                format!(
                    "wrong header: expected `{}`, found `{}`",
                    expected.join(","),
                    self.header.join(",")
                ),
            ))
        }
    }

    /// The data rows with their 1-based line numbers.
    pub fn rows(&self) -> impl Iterator<Item = Row<'_>> {
        (0..self.lines.len()).map(move |index| Row { file: self, index })
    }

    /// Number of data rows.
    pub fn len(&self) -> usize {
        self.lines.len()
    }

    /// Whether there are no data rows.
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }

    /// Field `col` of data row `index`.
    fn field(&self, index: usize, col: usize) -> &str {
        let width = self.header.len();
        if col >= width {
            return "";
        }
        let k = index * width + col;
        let start = if k == 0 { 0 } else { self.ends[k - 1] as usize };
        &self.text[start..self.ends[k] as usize]
    }
}

/// One data row of a [`CsvFile`], with typed, checked field access.
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    file: &'a CsvFile,
    index: usize,
}

impl<'a> Row<'a> {
    /// The row's 1-based line number.
    pub fn line(&self) -> u64 {
        u64::from(self.file.lines[self.index])
    }

    /// An error at this row.
    pub fn error(&self, problem: impl Into<String>) -> InputError {
        InputError::at(&self.file.path, self.line(), problem)
    }

    fn raw(&self, col: usize) -> &'a str {
        self.file.field(self.index, col)
    }

    /// Field `col`'s text, trimmed (empty for an empty field or a column the file lacks).
    pub fn text(&self, col: usize) -> &'a str {
        self.raw(col)
    }

    fn name(&self, col: usize) -> &str {
        self.file.header.get(col).map_or("?", String::as_str)
    }

    /// Field `col` as an unsigned integer below `bound`.
    pub fn index(&self, col: usize, bound: usize) -> Result<usize, InputError> {
        let raw = self.raw(col);
        let v: usize = raw.parse().map_err(|_| {
            self.error(format!(
                "field `{}`: expected a non-negative integer, found `{raw}`",
                self.name(col)
            ))
        })?;
        if v >= bound {
            return Err(self.error(format!(
                "field `{}`: {v} is out of range (expected 0..{bound})",
                self.name(col)
            )));
        }
        Ok(v)
    }

    /// Field `col` as an integer of any size (for time stamps and episode numbers).
    pub fn integer(&self, col: usize) -> Result<u64, InputError> {
        let raw = self.raw(col);
        raw.parse().map_err(|_| {
            self.error(format!(
                "field `{}`: expected a non-negative integer, found `{raw}`",
                self.name(col)
            ))
        })
    }

    /// Field `col` as a finite number.
    pub fn number(&self, col: usize) -> Result<f64, InputError> {
        let raw = self.raw(col);
        let v: f64 = raw.parse().map_err(|_| {
            self.error(format!(
                "field `{}`: expected a number, found `{raw}`",
                self.name(col)
            ))
        })?;
        if !v.is_finite() {
            return Err(self.error(format!(
                "field `{}`: expected a finite number, found `{raw}`",
                self.name(col)
            )));
        }
        Ok(v)
    }
}
