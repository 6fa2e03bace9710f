//! SMP requests: what `hwirl flash` encodes and the firmware decodes.

use super::*;

/// One image upload request (a chunk).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Upload<'a> {
    /// The image number (0: hwirl has one image).
    pub image: u32,
    /// Offset of `data` in the image.
    pub off: u32,
    /// The bytes.
    pub data: &'a [u8],
    /// The image length (at offset 0).
    pub len: Option<u32>,
    /// SHA-256 of the whole image (at offset 0): names the upload, so it can resume.
    pub sha: Option<Digest>,
    /// Refuse an image that is not newer (at offset 0).
    pub upgrade: bool,
}

/// A request hwirl implements.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Request<'a> {
    /// OS echo.
    Echo {
        /// The text.
        d: &'a str,
    },
    /// OS reset.
    Reset,
    /// OS MCUmgr parameters.
    Params,
    /// OS bootloader information.
    BootloaderInfo {
        /// What to ask (`"mode"`), or its name when absent.
        query: Option<&'a str>,
    },
    /// Image state read.
    StateRead,
    /// Image state write: mark the image with `hash` for test, or confirm it (the running
    /// image when `hash` is absent).
    StateWrite {
        /// The image's hash.
        hash: Option<Digest>,
        /// Confirm (permanent) rather than test.
        confirm: bool,
    },
    /// Image upload.
    Upload(Upload<'a>),
    /// Statistics: the list of groups.
    StatList,
    /// Statistics: one group's values.
    StatGroup {
        /// The group's name.
        name: &'a str,
    },
    /// Image erase (the slot that is not running).
    Erase {
        /// The slot (1, the secondary, if absent).
        slot: Option<u32>,
    },
    /// File download: the chunk of file `name` at `off` ([`file`](mod@file)).
    FileDownload {
        /// The file's name.
        name: &'a str,
        /// The offset asked for.
        off: u64,
    },
    /// File upload: a chunk of file `name` ([`file`](mod@file)).
    FileUpload {
        /// The file's name.
        name: &'a str,
        /// The chunk's offset.
        off: u64,
        /// The chunk.
        data: &'a [u8],
        /// The file's length (at offset 0).
        len: Option<u64>,
    },
    /// File status: the length of file `name`.
    FileStatus {
        /// The file's name.
        name: &'a str,
    },
}

impl<'a> Request<'a> {
    /// The request's operation, group and command id.
    pub const fn route(&self) -> (Op, u16, u8) {
        match self {
            Request::Echo { .. } => (Op::Write, group::OS, os::ECHO),
            Request::Reset => (Op::Write, group::OS, os::RESET),
            Request::Params => (Op::Read, group::OS, os::PARAMS),
            Request::BootloaderInfo { .. } => (Op::Read, group::OS, os::BOOTLOADER_INFO),
            Request::StateRead => (Op::Read, group::IMAGE, image::STATE),
            Request::StateWrite { .. } => (Op::Write, group::IMAGE, image::STATE),
            Request::Upload(_) => (Op::Write, group::IMAGE, image::UPLOAD),
            Request::Erase { .. } => (Op::Write, group::IMAGE, image::ERASE),
            Request::StatList => (Op::Read, group::STATISTICS, stats::id::LIST_OF_GROUPS),
            Request::StatGroup { .. } => (Op::Read, group::STATISTICS, stats::id::GROUP_DATA),
            Request::FileDownload { .. } => (Op::Read, group::FILE, file::id::FILE),
            Request::FileUpload { .. } => (Op::Write, group::FILE, file::id::FILE),
            Request::FileStatus { .. } => (Op::Read, group::FILE, file::id::STATUS),
        }
    }

    /// Decode a request packet (header and body).
    ///
    /// # Errors
    /// A bad header or length, a body that is not the command's map, an unsupported
    /// command.
    pub fn decode(packet: &'a [u8]) -> Result<(Header, Request<'a>), SmpError> {
        let (header, body) = split(packet)?;
        let route = (header.op, header.group, header.id);
        let mut d = Decoder::new(body);
        let request = match route {
            (Op::Write, group::OS, os::ECHO) => Request::Echo {
                d: text_field(&mut d, "d")?.ok_or(SmpError::Missing("d"))?,
            },
            (Op::Write, group::OS, os::RESET) => {
                skip_fields(&mut d)?;
                Request::Reset
            }
            (Op::Read, group::OS, os::PARAMS) => {
                skip_fields(&mut d)?;
                Request::Params
            }
            (Op::Read, group::OS, os::BOOTLOADER_INFO) => Request::BootloaderInfo {
                query: text_field(&mut d, "query")?,
            },
            (Op::Read, group::IMAGE, image::STATE) => {
                skip_fields(&mut d)?;
                Request::StateRead
            }
            (Op::Write, group::IMAGE, image::STATE) => {
                let (mut hash, mut confirm) = (None, false);
                fields(&mut d, |key, d| {
                    match key {
                        "hash" => hash = Some(digest(d)?),
                        "confirm" => confirm = d.bool()?,
                        _ => d.skip()?,
                    }
                    Ok(())
                })?;
                Request::StateWrite { hash, confirm }
            }
            (Op::Write, group::IMAGE, image::UPLOAD) => {
                let mut u = Upload {
                    image: 0,
                    off: 0,
                    data: &[],
                    len: None,
                    sha: None,
                    upgrade: false,
                };
                let (mut off, mut data) = (None, None);
                fields(&mut d, |key, d| {
                    match key {
                        "off" => off = Some(d.u32()?),
                        "data" => data = Some(d.bytes()?),
                        "len" => u.len = Some(d.u32()?),
                        "image" => u.image = d.u32()?,
                        "sha" => u.sha = Some(digest(d)?),
                        "upgrade" => u.upgrade = d.bool()?,
                        _ => d.skip()?,
                    }
                    Ok(())
                })?;
                u.off = off.ok_or(SmpError::Missing("off"))?;
                u.data = data.ok_or(SmpError::Missing("data"))?;
                Request::Upload(u)
            }
            (Op::Write, group::IMAGE, image::ERASE) => {
                let mut slot = None;
                fields(&mut d, |key, d| {
                    if key == "slot" {
                        slot = Some(d.u32()?);
                    } else {
                        d.skip()?;
                    }
                    Ok(())
                })?;
                Request::Erase { slot }
            }
            (Op::Read, group::STATISTICS, stats::id::LIST_OF_GROUPS) => {
                skip_fields(&mut d)?;
                Request::StatList
            }
            (Op::Read, group::STATISTICS, stats::id::GROUP_DATA) => Request::StatGroup {
                name: text_field(&mut d, "name")?.ok_or(SmpError::Missing("name"))?,
            },
            (Op::Read, group::FILE, file::id::FILE) => file::download(&mut d)?,
            (Op::Write, group::FILE, file::id::FILE) => file::upload(&mut d)?,
            (Op::Read, group::FILE, file::id::STATUS) => Request::FileStatus {
                name: text_field(&mut d, "name")?.ok_or(SmpError::Missing("name"))?,
            },
            (_, group, id) => return Err(SmpError::Unsupported { group, id }),
        };
        Ok((header, request))
    }

    /// Encode the request as a packet (SMP v2) with sequence number `seq` into `out`;
    /// returns the packet's length.
    ///
    /// # Errors
    /// `out` is too small ([`SmpError::TooLong`]).
    pub fn encode(&self, seq: u8, out: &mut [u8]) -> Result<usize, SmpError> {
        let (op, group, id) = self.route();
        packet(op, 1, group, seq, id, out, |e| {
            match self {
                Request::Echo { d } => {
                    e.map(1)?.str("d")?.str(d)?;
                }
                Request::Reset | Request::Params | Request::StateRead | Request::StatList => {
                    e.map(0)?;
                }
                Request::BootloaderInfo { query } => match query {
                    Some(q) => {
                        e.map(1)?.str("query")?.str(q)?;
                    }
                    None => {
                        e.map(0)?;
                    }
                },
                Request::StateWrite { hash, confirm } => {
                    e.map(u64::from(hash.is_some()).saturating_add(1))?;
                    if let Some(h) = hash {
                        e.str("hash")?.bytes(h)?;
                    }
                    e.str("confirm")?.bool(*confirm)?;
                }
                Request::Upload(u) => {
                    let first = u.off == 0;
                    let n = [u.len.is_some(), u.sha.is_some(), first, first]
                        .iter()
                        .filter(|&&b| b)
                        .count() as u64;
                    let n = n.saturating_add(2);
                    e.map(n)?;
                    if first {
                        e.str("image")?.u32(u.image)?;
                        e.str("upgrade")?.bool(u.upgrade)?;
                    }
                    if let Some(len) = u.len {
                        e.str("len")?.u32(len)?;
                    }
                    if let Some(sha) = &u.sha {
                        e.str("sha")?.bytes(sha)?;
                    }
                    e.str("off")?.u32(u.off)?.str("data")?.bytes(u.data)?;
                }
                Request::StatGroup { name } | Request::FileStatus { name } => {
                    e.map(1)?.str("name")?.str(name)?;
                }
                Request::FileDownload { name, off } => {
                    e.map(2)?.str("off")?.u64(*off)?.str("name")?.str(name)?;
                }
                Request::FileUpload {
                    name,
                    off,
                    data,
                    len,
                } => {
                    e.map(u64::from(len.is_some()).saturating_add(3))?;
                    e.str("off")?.u64(*off)?.str("data")?.bytes(data)?;
                    e.str("name")?.str(name)?;
                    if let Some(len) = len {
                        e.str("len")?.u64(*len)?;
                    }
                }
                Request::Erase { slot } => match slot {
                    Some(s) => {
                        e.map(1)?.str("slot")?.u32(*s)?;
                    }
                    None => {
                        e.map(0)?;
                    }
                },
            }
            Ok(())
        })
    }
}

/// The text field `key` of a body whose other fields are skipped.
fn text_field<'b>(d: &mut Decoder<'b>, key: &str) -> Result<Option<&'b str>, SmpError> {
    let mut text = None;
    fields(d, |k, d| {
        if k == key {
            text = Some(d.str()?);
        } else {
            d.skip()?;
        }
        Ok(())
    })?;
    Ok(text)
}
