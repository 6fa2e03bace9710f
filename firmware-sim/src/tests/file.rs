//! The file group through `Firmware::handle`, with the bytes smpclient sends: the recorded
//! drive downloaded in chunks, an unknown name, an upload.

use hwirl_core::trajectory::{HEADER, MAX_ROW_LEN, row};
use hwirl_core::wire::smp::file::{CHUNK_LEN, DRIVE_FILE, fs_err};
use hwirl_core::wire::smp::{HEADER_LEN, UDP_PAYLOAD};

use super::*;
use crate::control::Controller;

fn clock() -> FakeClock {
    FAST
}

/// smpclient 7.3's `FileDownload(off=OFF, name=NAME)`: a v2 read of group 8, id 0, and
/// cbor2's map `{"off": OFF, "name": NAME}` (OFF below 65,536 here).
fn download_packet(off: u16, name: &str, version: u8) -> Vec<u8> {
    let mut body = std::vec![0xa2, 0x63, b'o', b'f', b'f'];
    match off {
        0..=23 => body.push(off as u8),
        24..=255 => body.extend_from_slice(&[0x18, off as u8]),
        _ => body.extend_from_slice(&[0x19, (off >> 8) as u8, off as u8]),
    }
    body.extend_from_slice(&[0x64, b'n', b'a', b'm', b'e', 0x60 + name.len() as u8]);
    body.extend_from_slice(name.as_bytes());
    let mut p = std::vec![version << 3, 0, 0, body.len() as u8, 0, 8, 3, 0];
    p.extend_from_slice(&body);
    p
}

#[test]
fn the_recorded_drive_downloads_in_chunks_as_smpclient_reads_it() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[]), &mut buf);
    let mut c = Controller::new(Pilot::Fallback, Default::default(), 21);
    let mut expected = HEADER.as_bytes().to_vec();
    let mut r = [0u8; MAX_ROW_LEN];
    for t in 0..800u64 {
        let (s, a) = c.step();
        fw.record_step(s, a);
        let n = row(t, s, a, &mut r);
        expected.extend_from_slice(&r[..n]);
    }
    // As smpclient's `download_file`: offset 0, then each answer's off + len(data).
    let (mut file, mut len, mut answers) = (Vec::new(), None, 0);
    let mut out = [0u8; BUF_SIZE];
    loop {
        let packet = download_packet(file.len() as u16, DRIVE_FILE, 1);
        let a = fw.handle(&packet, 4, &mut out, &mut buf, &mut clock());
        assert!(a.len <= UDP_PAYLOAD, "an answer of {} bytes", a.len);
        let (h, response) = Response::decode(&out[..a.len]).unwrap();
        assert_eq!((h.group, h.id, h.version), (8, 0, 1));
        let Response::FileChunk { off, data, len: l } = response else {
            panic!("not a chunk: {response:?}")
        };
        assert_eq!(off, file.len() as u64);
        assert_eq!(l.is_some(), off == 0, "len only in the first answer");
        len = len.or(l);
        assert!(!data.is_empty() && data.len() <= CHUNK_LEN);
        file.extend_from_slice(data);
        answers += 1;
        if file.len() as u64 == len.unwrap() {
            break;
        }
    }
    assert_eq!(file, expected);
    assert!(answers > 5, "{answers} answers");
    // File status: the length now.
    let status = Request::FileStatus { name: DRIVE_FILE };
    let mut packet = [0u8; 64];
    let n = status.encode(1, &mut packet).unwrap();
    let a = fw.handle(&packet[..n], 4, &mut out, &mut buf, &mut clock());
    assert_eq!(
        Response::decode(&out[..a.len]).unwrap().1,
        Response::FileLen {
            len: expected.len() as u64
        }
    );
}

#[test]
fn an_unknown_file_is_not_found_and_an_upload_is_refused_as_zephyr_answers() {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = start(flashed::<4>(0xff, &[]), &mut buf);
    let mut out = [0u8; BUF_SIZE];
    // v2: `{err: {group: 8, rc: FILE_NOT_FOUND}}`; v1: `{rc: MGMT_ERR_ENOENT}`.
    let a = fw.handle(
        &download_packet(0, "/lfs/nope", 1),
        4,
        &mut out,
        &mut buf,
        &mut clock(),
    );
    assert_eq!(
        &out[HEADER_LEN..a.len],
        &[
            0xa1,
            0x63,
            b'e',
            b'r',
            b'r',
            0xa2,
            0x65,
            b'g',
            b'r',
            b'o',
            b'u',
            b'p',
            8,
            0x62,
            b'r',
            b'c',
            fs_err::FILE_NOT_FOUND as u8
        ]
    );
    let a = fw.handle(
        &download_packet(0, "/lfs/nope", 0),
        4,
        &mut out,
        &mut buf,
        &mut clock(),
    );
    assert_eq!(
        &out[HEADER_LEN..a.len],
        &[0xa1, 0x62, b'r', b'c', rc::ENOENT as u8]
    );
    // An offset past the drive's end, and an upload.
    let a = fw.handle(
        &download_packet(500, DRIVE_FILE, 1),
        4,
        &mut out,
        &mut buf,
        &mut clock(),
    );
    assert_eq!(
        out[a.len - 1],
        fs_err::FILE_OFFSET_NOT_VALID as u8,
        "no download began"
    );
    let up = Request::FileUpload {
        name: DRIVE_FILE,
        off: 0,
        data: b"t,lane\n",
        len: Some(7),
    };
    let mut packet = [0u8; 64];
    let n = up.encode(2, &mut packet).unwrap();
    let a = fw.handle(&packet[..n], 4, &mut out, &mut buf, &mut clock());
    assert_eq!(
        Response::decode(&out[..a.len]).unwrap().1,
        Response::Error {
            rc: fs_err::READ_ONLY_FILESYSTEM,
            rsn: Default::default()
        }
    );
    assert_eq!(fw.drive_record().total(), 0);
}
