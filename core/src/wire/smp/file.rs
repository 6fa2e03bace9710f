//! The file management group (group 8), as Zephyr's MCUmgr `fs_mgmt` defines it and
//! smpclient speaks it: what `smpmgr file download NAME` and `smpmgr file read-size NAME`
//! read. The vehicle has one file, its recorded drive ([`DRIVE_FILE`], the trajectory CSV of
//! [`crate::trajectory`]), and no writable file system.
//!
//! | id | request | response |
//! | --- | --- | --- |
//! | 0 download (read) | `{off: uint, name: text}` | `{off, data: bytes, len}` (`len`, the file's length, only at `off` 0) |
//! | 0 upload (write) | `{off, name, data, len?}` | refused: `FS_MGMT_ERR_READ_ONLY_FILESYSTEM` |
//! | 1 status (read) | `{name}` | `{len}` |
//!
//! The client asks for the next offset (`off + len(data)`) until it has `len` bytes; the
//! server chooses each answer's size: at most [`CHUNK_LEN`] bytes of data, so that the
//! answer fits one UDP datagram of [`UDP_PAYLOAD`] bytes (and a serial frame).
//!
//! Errors of this group are the group's own codes ([`fs_err`]): to an SMP v2 request as
//! `{err: {group: 8, rc}}`, to a v1 request as the `MGMT_ERR` code Zephyr translates them
//! to ([`legacy_rc`]), both built by [`error`].

use super::*;

/// Command ids of the file group.
pub mod id {
    /// Download (read) or upload (write) a chunk of a file.
    pub const FILE: u8 = 0;
    /// The length of a file (read).
    pub const STATUS: u8 = 1;
}

/// `FS_MGMT_ERR` codes (the `rc` of the group's v2 errors).
pub mod fs_err {
    /// Unknown error.
    pub const UNKNOWN: u16 = 1;
    /// The name is not a valid file name.
    pub const FILE_INVALID_NAME: u16 = 2;
    /// No file of that name.
    pub const FILE_NOT_FOUND: u16 = 3;
    /// The offset is not valid: the file changed since the download began.
    pub const FILE_OFFSET_NOT_VALID: u16 = 11;
    /// The offset is past the end of the file.
    pub const FILE_OFFSET_LARGER_THAN_FILE: u16 = 12;
    /// The file system is read-only: no upload.
    pub const READ_ONLY_FILESYSTEM: u16 = 15;
}

/// The name of the vehicle's recorded drive.
pub const DRIVE_FILE: &str = "/drive.csv";

/// Longest file name a request may carry (Zephyr's default `CONFIG_MCUMGR_GRP_FS_PATH_LEN`).
pub const NAME_LEN: usize = 64;

/// Bytes of a download answer around its data, at most: the header, a 3-entry map, `off`
/// and `len` as 64-bit integers, the data's 3-byte length.
const ANSWER_OVERHEAD: usize = HEADER_LEN + 1 + (4 + 9) + (5 + 3) + (4 + 9);

/// Data bytes of one download answer: the answer fits [`UDP_PAYLOAD`].
pub const CHUNK_LEN: usize = UDP_PAYLOAD - ANSWER_OVERHEAD;

const _: () = assert!(CHUNK_LEN > 0 && UDP_PAYLOAD <= BUF_SIZE);

/// The `MGMT_ERR` code Zephyr answers an SMP v1 request with for the group's code `err`.
pub const fn legacy_rc(err: u16) -> u16 {
    match err {
        fs_err::FILE_INVALID_NAME => rc::EINVAL,
        fs_err::FILE_NOT_FOUND => rc::ENOENT,
        _ => rc::EUNKNOWN,
    }
}

/// The answer carrying the group's error `err` ([`fs_err`]).
pub const fn error<'a>(err: u16) -> Response<'a> {
    Response::GroupError {
        group: group::FILE,
        rc: err,
        legacy: legacy_rc(err),
    }
}

/// The download request's fields.
pub(super) fn download<'b>(d: &mut Decoder<'b>) -> Result<Request<'b>, SmpError> {
    let (mut name, mut off) = (None, None);
    fields(d, |key, d| {
        match key {
            "name" => name = Some(d.str()?),
            "off" => off = Some(d.u64()?),
            _ => d.skip()?,
        }
        Ok(())
    })?;
    Ok(Request::FileDownload {
        name: name.ok_or(SmpError::Missing("name"))?,
        off: off.ok_or(SmpError::Missing("off"))?,
    })
}

/// The upload request's fields.
pub(super) fn upload<'b>(d: &mut Decoder<'b>) -> Result<Request<'b>, SmpError> {
    let (mut name, mut off, mut data, mut len) = (None, None, None, None);
    fields(d, |key, d| {
        match key {
            "name" => name = Some(d.str()?),
            "off" => off = Some(d.u64()?),
            "data" => data = Some(d.bytes()?),
            "len" => len = Some(d.u64()?),
            _ => d.skip()?,
        }
        Ok(())
    })?;
    Ok(Request::FileUpload {
        name: name.ok_or(SmpError::Missing("name"))?,
        off: off.ok_or(SmpError::Missing("off"))?,
        data: data.ok_or(SmpError::Missing("data"))?,
        len,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v2_read(id: u8, body: &[u8]) -> std::vec::Vec<u8> {
        let mut p = std::vec![0x08, 0, 0, body.len() as u8, 0, 8, 5, id];
        p.extend_from_slice(body);
        p
    }

    /// The bytes smpclient 7.3 sends for `file download /drive.csv` (a v2 read, group 8,
    /// cbor2's map `{"off": 0, "name": "/drive.csv"}`) and `file upload`, and the answers'
    /// bytes as smpclient's `FileDownloadResponse` and `ErrorV2` read them.
    #[test]
    fn file_requests_decode_and_answers_are_zephyrs() {
        let mut body = std::vec![
            0xa2, 0x63, b'o', b'f', b'f', 0x00, 0x64, b'n', b'a', b'm', b'e'
        ];
        body.push(0x6a);
        body.extend_from_slice(b"/drive.csv");
        let packet = v2_read(id::FILE, &body);
        let (h, r) = Request::decode(&packet).unwrap();
        assert_eq!(
            r,
            Request::FileDownload {
                name: DRIVE_FILE,
                off: 0
            }
        );
        let mut buf = [0u8; BUF_SIZE];
        let n = r.encode(5, &mut buf).unwrap();
        assert_eq!(&buf[..n], packet.as_slice());
        // The first answer: off, data, len.
        let a = Response::FileChunk {
            off: 0,
            data: b"t,",
            len: Some(30),
        };
        let n = a.encode(&h, &mut buf).unwrap();
        assert_eq!(
            &buf[HEADER_LEN..n],
            &[
                0xa3, 0x63, b'o', b'f', b'f', 0x00, 0x64, b'd', b'a', b't', b'a', 0x42, b't', b',',
                0x63, b'l', b'e', b'n', 0x18, 30
            ]
        );
        assert_eq!(buf[0], 0x09, "a v2 read answer");
        assert_eq!(Response::decode(&buf[..n]).unwrap().1, a);
        // A file that is not there: `{err: {group: 8, rc: 3}}` to v2, `{rc: 5}` to v1.
        let e = error(fs_err::FILE_NOT_FOUND);
        let n = e.encode(&h, &mut buf).unwrap();
        assert_eq!(
            &buf[HEADER_LEN..n],
            &[
                0xa1, 0x63, b'e', b'r', b'r', 0xa2, 0x65, b'g', b'r', b'o', b'u', b'p', 0x08, 0x62,
                b'r', b'c', 0x03
            ]
        );
        let v1 = Header { version: 0, ..h };
        let n = e.encode(&v1, &mut buf).unwrap();
        assert_eq!(&buf[HEADER_LEN..n], &[0xa1, 0x62, b'r', b'c', 0x05]);
        assert_eq!(buf[0], 0x01, "a v1 read answer");

        // An upload: a v2 write with the name, offset, data and length.
        let up = Request::FileUpload {
            name: "/lfs/x",
            off: 0,
            data: b"abc",
            len: Some(3),
        };
        let n = up.encode(6, &mut buf).unwrap();
        assert_eq!(Request::decode(&buf[..n]).unwrap().1, up);
        assert_eq!(buf[0] & 0b111, 2, "a write");
        let status = Request::FileStatus { name: DRIVE_FILE };
        let n = status.encode(7, &mut buf).unwrap();
        let (h, back) = Request::decode(&buf[..n]).unwrap();
        assert_eq!(back, status);
        let n = Response::FileLen { len: 17_000 }
            .encode(&h, &mut buf)
            .unwrap();
        assert_eq!(
            Response::decode(&buf[..n]).unwrap().1,
            Response::FileLen { len: 17_000 }
        );
        // Missing fields are refused.
        let body = [0xa1, 0x63, b'o', b'f', b'f', 0x00];
        assert_eq!(
            Request::decode(&v2_read(id::FILE, &body)).unwrap_err(),
            SmpError::Missing("name")
        );
    }

    #[test]
    fn the_largest_answer_fits_a_datagram() {
        let h = Header {
            op: Op::Read,
            version: 1,
            flags: 0,
            len: 0,
            group: group::FILE,
            seq: 0,
            id: id::FILE,
        };
        let data = [b'x'; CHUNK_LEN];
        let mut buf = [0u8; BUF_SIZE];
        let n = Response::FileChunk {
            off: u64::MAX,
            data: &data,
            len: Some(u64::MAX),
        }
        .encode(&h, &mut buf)
        .unwrap();
        // Exactly one datagram: no smaller chunk than the worst case needs.
        assert_eq!(n, UDP_PAYLOAD);
    }
}
