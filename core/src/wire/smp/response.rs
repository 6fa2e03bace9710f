//! SMP responses: what the firmware encodes and `hwirl flash` decodes.

use super::*;

/// One image slot in a state answer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImageState {
    /// 0: the running (primary) slot; 1: the other.
    pub slot: u8,
    /// The image version, `major.minor.revision.build`.
    pub version: heapless::String<VERSION_LEN>,
    /// The image hash.
    pub hash: Digest,
    /// Valid: it can boot.
    pub bootable: bool,
    /// Boots (in its test state) at the next reset.
    pub pending: bool,
    /// Confirmed.
    pub confirmed: bool,
    /// Running now.
    pub active: bool,
    /// Pending and already confirmed: will not revert.
    pub permanent: bool,
}

/// The image states of both slots (only slots that hold a valid image).
pub type ImageStates = heapless::Vec<ImageState, 2>;

/// An answer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Response<'a> {
    /// Echo's answer.
    Echo {
        /// The text echoed.
        r: &'a str,
    },
    /// An empty success (reset, erase).
    Done,
    /// The MCUmgr parameters.
    Params {
        /// [`BUF_SIZE`].
        buf_size: u32,
        /// [`BUF_COUNT`].
        buf_count: u32,
    },
    /// The bootloader information: its name.
    Bootloader {
        /// `"MCUboot"`.
        name: &'a str,
    },
    /// The bootloader information's answer to `query: "mode"`.
    BootMode {
        /// The mode ([`mcuboot_mode`]).
        mode: i32,
        /// The bootloader refuses an image whose version is below the running one's.
        no_downgrade: bool,
    },
    /// The image states (state read and write).
    States(ImageStates),
    /// An upload's progress.
    Upload {
        /// The next offset the firmware expects (the length when complete).
        off: u32,
        /// At the end: whether the received image has the announced SHA-256.
        matched: Option<bool>,
    },
    /// The statistics groups' names.
    StatList(stats::GroupNames<'a>),
    /// One statistics group's values.
    Stats(stats::StatGroup<'a>),
    /// A chunk of a downloaded file ([`file`](mod@file)).
    FileChunk {
        /// Where in the file `data` starts.
        off: u64,
        /// The bytes.
        data: &'a [u8],
        /// The file's length (in the answer at offset 0).
        len: Option<u64>,
    },
    /// A file's length (file status).
    FileLen {
        /// Bytes.
        len: u64,
    },
    /// A group's own error, as Zephyr answers it: `{err: {group, rc}}` to an SMP v2
    /// request, `{rc: legacy}` to a v1 request (built by [`file::error`]).
    GroupError {
        /// The group.
        group: u16,
        /// The group's code.
        rc: u16,
        /// The `MGMT_ERR` code a v1 answer carries.
        legacy: u16,
    },
    /// An error: an `MGMT_ERR` code and a reason.
    Error {
        /// The code ([`rc`]).
        rc: u16,
        /// Why, in one line.
        rsn: heapless::String<REASON_LEN>,
    },
}

impl<'a> Response<'a> {
    /// An error answer; the reason is cut at [`REASON_LEN`] bytes.
    pub fn error(rc: u16, reason: impl fmt::Display) -> Response<'a> {
        let mut rsn = Reason(heapless::String::new());
        let _ = write!(rsn, "{reason}");
        Response::Error { rc, rsn: rsn.0 }
    }

    /// Encode the answer to a request with `header` into `out`; returns the length.
    ///
    /// # Errors
    /// `out` is too small.
    pub fn encode(&self, header: &Header, out: &mut [u8]) -> Result<usize, SmpError> {
        packet(
            header.op.response(),
            header.version,
            header.group,
            header.seq,
            header.id,
            out,
            |e| {
                match self {
                    Response::Echo { r } => {
                        e.map(1)?.str("r")?.str(r)?;
                    }
                    Response::Done => {
                        e.map(0)?;
                    }
                    Response::Params {
                        buf_size,
                        buf_count,
                    } => {
                        e.map(2)?;
                        e.str("buf_size")?.u32(*buf_size)?;
                        e.str("buf_count")?.u32(*buf_count)?;
                    }
                    Response::Bootloader { name } => {
                        e.map(1)?.str("bootloader")?.str(name)?;
                    }
                    Response::BootMode { mode, no_downgrade } => {
                        e.map(u64::from(*no_downgrade).saturating_add(1))?;
                        e.str("mode")?.i32(*mode)?;
                        if *no_downgrade {
                            e.str("no-downgrade")?.bool(true)?;
                        }
                    }
                    Response::States(states) => {
                        e.map(1)?.str("images")?.array(states.len() as u64)?;
                        for s in states {
                            let flags = [
                                ("bootable", s.bootable),
                                ("pending", s.pending),
                                ("confirmed", s.confirmed),
                                ("active", s.active),
                                ("permanent", s.permanent),
                            ];
                            e.map((flags.len() as u64).saturating_add(3))?;
                            e.str("slot")?.u8(s.slot)?;
                            e.str("version")?.str(&s.version)?;
                            e.str("hash")?.bytes(&s.hash)?;
                            for (k, v) in flags {
                                e.str(k)?.bool(v)?;
                            }
                        }
                    }
                    Response::Upload { off, matched } => {
                        e.map(u64::from(matched.is_some()).saturating_add(1))?;
                        e.str("off")?.u32(*off)?;
                        if let Some(m) = matched {
                            e.str("match")?.bool(*m)?;
                        }
                    }
                    Response::StatList(names) => {
                        e.map(1)?.str("stat_list")?.array(names.len() as u64)?;
                        for n in names {
                            e.str(n)?;
                        }
                    }
                    Response::Stats(g) => {
                        e.map(2)?.str("name")?.str(g.name)?;
                        e.str("fields")?.map(g.fields.len() as u64)?;
                        for (k, v) in &g.fields {
                            e.str(k)?.u64(*v)?;
                        }
                    }
                    Response::Error { rc, rsn } => {
                        e.map(2)?.str("rc")?.u16(*rc)?.str("rsn")?.str(rsn)?;
                    }
                    Response::FileChunk { off, data, len } => {
                        e.map(u64::from(len.is_some()).saturating_add(2))?;
                        e.str("off")?.u64(*off)?.str("data")?.bytes(data)?;
                        if let Some(len) = len {
                            e.str("len")?.u64(*len)?;
                        }
                    }
                    Response::FileLen { len } => {
                        e.map(1)?.str("len")?.u64(*len)?;
                    }
                    Response::GroupError { group, rc, legacy } => {
                        if header.version == 0 {
                            e.map(1)?.str("rc")?.u16(*legacy)?;
                        } else {
                            e.map(1)?.str("err")?.map(2)?;
                            e.str("group")?.u16(*group)?.str("rc")?.u16(*rc)?;
                        }
                    }
                }
                Ok(())
            },
        )
    }

    /// Decode an answer packet; `header.group` and `header.id` say which command it
    /// answers. An `{rc, ...}` map with a non-zero `rc` (or a v2 `{err: {group, rc}}`)
    /// is an [`Response::Error`].
    ///
    /// # Errors
    /// A bad header or length, a body that is not the answer's map.
    pub fn decode(packet: &'a [u8]) -> Result<(Header, Response<'a>), SmpError> {
        let (header, body) = split(packet)?;
        let mut d = Decoder::new(body);
        let mut echo = None;
        let (mut bootloader, mut mode, mut no_downgrade) = (None, None, false);
        let (mut buf_size, mut buf_count) = (None, None);
        let mut states: Option<ImageStates> = None;
        let (mut off, mut matched) = (None, None);
        let (mut data, mut len) = (None, None);
        let (mut code, mut rsn) = (None, heapless::String::new());
        let (mut stat_list, mut stat_name, mut stat_fields) = (None, None, None);
        fields(&mut d, |key, d| {
            match key {
                "r" => echo = Some(d.str()?),
                "bootloader" => bootloader = Some(d.str()?),
                "mode" => mode = Some(d.i32()?),
                "no-downgrade" => no_downgrade = d.bool()?,
                "buf_size" => buf_size = Some(d.u32()?),
                "buf_count" => buf_count = Some(d.u32()?),
                "images" => states = Some(image_states(d)?),
                "off" => off = Some(d.u64()?),
                "data" => data = Some(d.bytes()?),
                "len" => len = Some(d.u64()?),
                "match" => matched = Some(d.bool()?),
                "rc" => code = Some(d.u16()?),
                "rsn" => {
                    for c in d.str()?.chars() {
                        if rsn.push(c).is_err() {
                            break;
                        }
                    }
                }
                "err" => code = Some(v2_error(d)?),
                "stat_list" => stat_list = Some(stats::group_names(d)?),
                "name" => stat_name = Some(d.str()?),
                "fields" => stat_fields = Some(stats::group_fields(d)?),
                _ => d.skip()?,
            }
            Ok(())
        })?;
        if let Some(rc) = code.filter(|&rc| rc != 0) {
            return Ok((header, Response::Error { rc, rsn }));
        }
        let response = match (header.group, header.id) {
            (group::OS, os::ECHO) => Response::Echo {
                r: echo.ok_or(SmpError::Missing("r"))?,
            },
            (group::OS, os::PARAMS) => Response::Params {
                buf_size: buf_size.ok_or(SmpError::Missing("buf_size"))?,
                buf_count: buf_count.ok_or(SmpError::Missing("buf_count"))?,
            },
            (group::OS, os::BOOTLOADER_INFO) => match (mode, bootloader) {
                (Some(mode), _) => Response::BootMode { mode, no_downgrade },
                (None, name) => Response::Bootloader {
                    name: name.ok_or(SmpError::Missing("bootloader"))?,
                },
            },
            (group::IMAGE, image::STATE) => {
                Response::States(states.ok_or(SmpError::Missing("images"))?)
            }
            (group::IMAGE, image::UPLOAD) => Response::Upload {
                off: off
                    .ok_or(SmpError::Missing("off"))
                    .and_then(|o| u32::try_from(o).map_err(|_| SmpError::Cbor))?,
                matched,
            },
            (group::FILE, file::id::FILE) => Response::FileChunk {
                off: off.ok_or(SmpError::Missing("off"))?,
                data: data.ok_or(SmpError::Missing("data"))?,
                len,
            },
            (group::FILE, file::id::STATUS) => Response::FileLen {
                len: len.ok_or(SmpError::Missing("len"))?,
            },
            (group::STATISTICS, stats::id::LIST_OF_GROUPS) => {
                Response::StatList(stat_list.ok_or(SmpError::Missing("stat_list"))?)
            }
            (group::STATISTICS, stats::id::GROUP_DATA) => Response::Stats(stats::StatGroup {
                name: stat_name.ok_or(SmpError::Missing("name"))?,
                fields: stat_fields.ok_or(SmpError::Missing("fields"))?,
            }),
            _ => Response::Done,
        };
        Ok((header, response))
    }
}
