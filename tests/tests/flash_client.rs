//! The flashing client (`hwirl::flash`) against fake firmwares that misbehave in one
//! chosen way: silent, stuck, busy. (The real firmware is in `firmware.rs`.)
//!
//! Each fake listens on its own loopback address (127.0.14.x), on a free port.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use hwirl::core::wire::smp::{BUF_SIZE, ImageStates, Request, Response, rc};
use hwirl::flash::{FlashConfig, FlashError, Target, flash};

/// The MCUmgr parameters every fake but the silent one answers.
const PARAMS: Response<'static> = Response::Params {
    buf_size: BUF_SIZE as u32,
    buf_count: 1,
};

/// A fake firmware on `addr` answering every request with `answer(request)` (or nothing).
fn fake_firmware(addr: &str, answer: fn(Request<'_>) -> Option<Response<'static>>) -> SocketAddr {
    let s = UdpSocket::bind(addr).unwrap();
    let addr = s.local_addr().unwrap();
    std::thread::spawn(move || {
        let mut buf = [0u8; BUF_SIZE];
        let mut out = [0u8; BUF_SIZE];
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        while let Ok((n, peer)) = s.recv_from(&mut buf) {
            let Ok((h, r)) = Request::decode(&buf[..n]) else {
                continue;
            };
            if let Some(resp) = answer(r) {
                let m = resp.encode(&h, &mut out).unwrap();
                let _ = s.send_to(&out[..m], peer);
            }
        }
    });
    addr
}

/// Finding: `hwirl flash` resent Finish forever to a firmware that kept refusing it.
/// Every retry is bounded: a silent firmware, and one that never advances the offset.
#[test]
fn every_client_retry_is_bounded() {
    let quick = FlashConfig::default()
        .with_timeout(Duration::from_millis(20))
        .with_backoff(Duration::from_millis(1), Duration::from_millis(2))
        .with_retries(5);
    let silent = fake_firmware("127.0.14.7:0", |_| None);
    let t = Instant::now();
    let err = flash(&Target::Udp(silent), &[0; 100], &quick, &mut |_, _| {}).unwrap_err();
    assert!(matches!(err, FlashError::Timeout { tries: 6, .. }), "{err}");
    assert!(t.elapsed() < Duration::from_secs(5));
    let stuck = fake_firmware("127.0.14.8:0", |r| {
        Some(match r {
            Request::Params => PARAMS,
            _ => Response::Upload {
                off: 0,
                matched: None,
            },
        })
    });
    let err = flash(&Target::Udp(stuck), &[0; 3000], &quick, &mut |_, _| {}).unwrap_err();
    assert!(
        matches!(err, FlashError::Stalled { off: 0, tries: 6 }),
        "{err}"
    );
}

/// Upload answers of the busy fake that are `EBUSY` (the first [`BUSY_ANSWERS`]).
static BUSY_SO_FAR: AtomicU32 = AtomicU32::new(0);
const BUSY_ANSWERS: u32 = 6;

/// A firmware that accepts everything, except that its first uploads are answered busy
/// (another client's session, as MCUmgr answers it).
fn busy_then_willing(r: Request<'_>) -> Option<Response<'static>> {
    Some(match r {
        Request::Params => PARAMS,
        Request::Upload(_) if BUSY_SO_FAR.fetch_add(1, Ordering::SeqCst) < BUSY_ANSWERS => {
            Response::error(rc::EBUSY, "another client's upload is in progress")
        }
        Request::Upload(u) => Response::Upload {
            off: u.off + u.data.len() as u32,
            matched: None,
        },
        Request::StateRead => Response::States(ImageStates::new()),
        _ => Response::Done,
    })
}

/// Issue 25: `hwirl flash` failed at the first `EBUSY`; it waits out another client's
/// session with its backoff, for up to `busy_wait`, and fails at once with a zero wait.
#[test]
fn a_busy_firmware_is_waited_out() {
    let busy = fake_firmware("127.0.14.9:0", busy_then_willing);
    let patient = FlashConfig::default()
        .with_timeout(Duration::from_millis(200))
        .with_backoff(Duration::from_millis(1), Duration::from_millis(20))
        .with_retries(2);
    let impatient = patient.with_busy_wait(Duration::ZERO);
    let err = flash(&Target::Udp(busy), &[7; 3000], &impatient, &mut |_, _| {}).unwrap_err();
    assert!(
        matches!(err, FlashError::Refused { rc: rc::EBUSY, .. }),
        "{err}"
    );
    let report = flash(&Target::Udp(busy), &[7; 3000], &patient, &mut |_, _| {}).unwrap();
    // Six busy answers (the first to the impatient client), then the 3,000 bytes in three
    // chunks of 1,376.
    assert_eq!(BUSY_SO_FAR.load(Ordering::SeqCst), BUSY_ANSWERS + 3);
    assert_eq!(report.first_chunk, 1376);
    assert!(report.busy > Duration::ZERO, "{report:?}");
    assert_eq!(report.retransmissions, 0, "a busy answer is not a loss");
}
