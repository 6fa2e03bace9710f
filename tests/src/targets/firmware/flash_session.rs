//! [`flash_session`](super::flash_session): a fuzzer-chosen sequence of protocol messages
//! and a fuzzer-chosen power-cut point; after the reboot the firmware boots the old or the
//! new image, never an invalid one.

use super::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Which {
    /// [`new_image`] (sequence 2).
    New,
    /// [`old_image`] (sequence 1: stale once it runs).
    Old,
}

impl Which {
    fn bytes(self) -> &'static [u8] {
        match self {
            Which::New => new_image(),
            Which::Old => old_image(),
        }
    }
}

/// One step of a [`flash_session`] input.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Op {
    /// An image state read.
    StateRead,
    /// The real image's first upload request (offset 0, length, SHA-256, first chunk).
    Start(Which),
    /// The real image's next chunk, at the offset the firmware expects.
    NextChunk(Which),
    /// Up to `len` bytes of the real image at `offset`.
    ChunkAt(Which, u16, u16),
    /// A state write confirming the new image by its hash.
    ConfirmNew,
    /// A state write confirming the running image (no hash).
    ConfirmRunning,
    /// A state write (test) of a hash of one repeated byte (0: the new image's hash).
    TestHash(u8),
    /// An upload start with any length and a SHA-256 of one repeated byte.
    BogusStart(u32, u8),
    /// An upload chunk of any bytes at any offset.
    BogusChunk(u32, Vec<u8>),
    /// A reset: boot again, without the control loop's self-test (requests can arrive
    /// before it, as in `hwirl-fw serve`).
    Reset,
    /// The control loop's self-test of a test boot, and its confirmation.
    SelfTest,
    /// The requests come from another client from now on.
    OtherClient,
    /// The whole update of the real image (upload, `os reset`), as `hwirl flash` sends it.
    Update(Which),
    /// Cut the power after this many more byte operations (modulo [`CUT_RANGE`]).
    Cut(u16),
    /// An image erase.
    Erase,
}

const OPS: u8 = 15;
const MAX_OPS: usize = 32;
/// Power-cut points are taken modulo this (an update is about 10,000 byte operations).
pub const CUT_RANGE: u64 = 16_384;

impl Op {
    fn read(input: &mut Bytes<'_>) -> Op {
        let b = input.u8();
        let which = if b & 0x80 == 0 {
            Which::New
        } else {
            Which::Old
        };
        match (b & 0x7f) % OPS {
            0 => Op::StateRead,
            1 => Op::Start(which),
            2 => Op::NextChunk(which),
            3 => Op::ChunkAt(which, input.u16(), input.u16()),
            4 => Op::ConfirmNew,
            5 => Op::ConfirmRunning,
            6 => Op::TestHash(input.u8()),
            7 => Op::BogusStart(input.u32(), input.u8()),
            8 => {
                let offset = input.u32();
                let n = usize::from(input.u8()) * 2;
                Op::BogusChunk(offset, input.take(n).to_vec())
            }
            9 => Op::Reset,
            10 => Op::SelfTest,
            11 => Op::OtherClient,
            12 => Op::Update(which),
            13 => Op::Cut(input.u16()),
            _ => Op::Erase,
        }
    }

    /// Append the bytes `Op::read` reads back as this.
    pub fn write(&self, out: &mut Vec<u8>) {
        let code = |c: u8, w: &Which| c | if *w == Which::Old { 0x80 } else { 0 };
        match self {
            Op::StateRead => out.push(0),
            Op::Start(w) => out.push(code(1, w)),
            Op::NextChunk(w) => out.push(code(2, w)),
            Op::ChunkAt(w, offset, len) => {
                out.push(code(3, w));
                out.extend_from_slice(&offset.to_le_bytes());
                out.extend_from_slice(&len.to_le_bytes());
            }
            Op::ConfirmNew => out.push(4),
            Op::ConfirmRunning => out.push(5),
            Op::TestHash(b) => out.extend_from_slice(&[6, *b]),
            Op::BogusStart(len, d) => {
                out.push(7);
                out.extend_from_slice(&len.to_le_bytes());
                out.push(*d);
            }
            Op::BogusChunk(offset, data) => {
                assert!(data.len() <= 510 && data.len().is_multiple_of(2));
                out.push(8);
                out.extend_from_slice(&offset.to_le_bytes());
                out.push((data.len() / 2) as u8);
                out.extend_from_slice(data);
            }
            Op::Reset => out.push(9),
            Op::SelfTest => out.push(10),
            Op::OtherClient => out.push(11),
            Op::Update(w) => out.push(code(12, w)),
            Op::Cut(k) => {
                out.push(13);
                out.extend_from_slice(&k.to_le_bytes());
            }
            Op::Erase => out.push(14),
        }
    }
}

/// The layout of a [`flash_session`] input. Byte 0: bits 0-2 the flash model
/// ([`Model::from_bits`]); bit 3: start from an erased flash (else from the old image,
/// confirmed); bit 4: no power cut at first. Bytes 1-2 (only with a cut): the first cut
/// point, in byte operations from power-on, modulo [`CUT_RANGE`]. Then up to 32 [`Op`]s
/// ([`Op::Cut`] sets the next cut point).
pub fn session_input(model: Model, old: bool, cut: Option<u16>, ops: &[Op]) -> Vec<u8> {
    let mut out =
        vec![model.bits() | if old { 0 } else { 0x08 } | if cut.is_none() { 0x10 } else { 0 }];
    if let Some(c) = cut {
        out.extend_from_slice(&c.to_le_bytes());
    }
    for op in ops {
        op.write(&mut out);
    }
    out
}

/// What [`flash_session`] saw: for tests that check a seed still means what it meant.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SessionRun {
    /// Power cuts that happened.
    pub cuts: usize,
    /// What booted after each cut (`None`: the fallback).
    pub after_cuts: Vec<Option<u64>>,
    /// Answers the firmware gave.
    pub replies: Vec<Got>,
}

/// Model-based: a fuzzer-chosen sequence of SMP requests, resets and self-tests
/// ([`session_input`]) on a flash holding the old image (or none), with fuzzer-chosen
/// power cuts; after each cut the power comes back (a boot; commands may arrive before
/// the control loop's self-test, as in `hwirl-fw serve`). Never a panic, and:
///
/// * after every operation that may change what runs, the image the firmware would drive
///   with is the one it reports, validates, and is the old or the new image;
/// * after every cut, the firmware boots the old or the new image (validated, byte for
///   byte one of them), never an invalid one, and never nothing when the old image
///   existed; once the new image ran confirmed, it boots the new image;
/// * at the end, after a power cycle and the self-test, an uncut update of the new image
///   completes (or is refused as stale because the new image already runs), and the next
///   power-on boots it.
pub fn flash_session(data: &[u8]) {
    session_run(data);
}

/// [`flash_session`], returning what it saw.
pub fn session_run(data: &[u8]) -> SessionRun {
    let mut input = Bytes::new(data);
    let config = input.u8();
    let model = Model::from_bits(config);
    let old = config & 0x08 == 0;
    let cut = (config & 0x10 == 0).then(|| u64::from(input.u16()) % CUT_RANGE);
    let mut ops = Vec::new();
    while !input.is_empty() && ops.len() < MAX_OPS {
        ops.push(Op::read(&mut input));
    }
    with_write_size!(model.write_size, session(model, old, cut, &ops))
}

/// The image the firmware would drive with must be the one it reports, and the old or
/// the new one.
fn check_pilot<const W: usize>(fw: &Firmware<SimFlash<W>>, buf: &[u8]) {
    let bytes = booted_image(fw, buf);
    assert!(
        bytes.is_empty() || bytes == old_image() || bytes == new_image(),
        "runs an image that is neither the old nor the new one"
    );
}

/// What the session has seen so far, and what must hold after a cut.
#[derive(Debug, Default)]
struct Expect {
    old: bool,
    new_confirmed: bool,
}

impl Expect {
    fn check_boot<const W: usize>(&self, fw: &Firmware<SimFlash<W>>, buf: &[u8]) {
        check_pilot(fw, buf);
        let booted = fw.booted().sequence();
        if self.old {
            assert!(
                booted.is_some(),
                "nothing booted although the old image existed"
            );
        }
        if self.new_confirmed {
            assert_eq!(booted, Some(2), "the confirmed new image was lost");
        }
    }
}

/// Power comes back after a cut: the RAM state is gone, the firmware boots (uncut), and
/// what it boots is checked.
fn power_on<const W: usize>(
    fw: Firmware<SimFlash<W>>,
    buf: &mut [u8],
    expect: &Expect,
    run: &mut SessionRun,
) -> Firmware<SimFlash<W>> {
    let platform = *fw.platform();
    let mut flash = fw.into_flash();
    flash.power_on();
    let fw = Firmware::start(flash, platform, buf).expect("an uncut boot");
    expect.check_boot(&fw, buf);
    run.cuts += 1;
    run.after_cuts.push(fw.booted().sequence());
    fw
}

fn session<const W: usize>(model: Model, old: bool, cut: Option<u64>, ops: &[Op]) -> SessionRun {
    let platform = platform(model.erased);
    let base = if old { Base::Old } else { Base::Erased };
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let mut flash = SimFlash::<W>::from_bytes(template(model, base).to_vec(), model.erased, 7);
    flash.set_power_budget(cut);
    let mut fw = Firmware::new(flash, platform);
    let mut host = Host::default();
    let mut expect = Expect {
        old,
        new_confirmed: false,
    };
    let mut run = SessionRun::default();
    if fw.reboot(&mut buf).is_err() {
        fw = power_on(fw, &mut buf, &expect, &mut run);
    }
    let new_hash = image_digest(new_image());
    for op in ops {
        let reply = match op {
            Op::StateRead => Some(host.send(&mut fw, Request::StateRead, &mut buf)),
            Op::Start(w) => {
                let image = w.bytes();
                let r = upload(image, 0, CHUNK, Some(image_digest(image)));
                Some(host.send(&mut fw, r, &mut buf))
            }
            Op::NextChunk(w) => {
                let next = fw.session().map_or(0, |s| s.next as usize);
                let image = w.bytes();
                let r = upload(image, next, CHUNK, Some(image_digest(image)));
                Some(host.send(&mut fw, r, &mut buf))
            }
            Op::ChunkAt(w, offset, len) => {
                let image = w.bytes();
                let offset = usize::from(*offset) % image.len();
                let r = upload(image, offset, usize::from(*len), Some(image_digest(image)));
                Some(host.send(&mut fw, r, &mut buf))
            }
            Op::ConfirmNew => {
                let r = Request::StateWrite {
                    hash: Some(new_hash),
                    confirm: true,
                };
                Some(host.send(&mut fw, r, &mut buf))
            }
            Op::ConfirmRunning => {
                let r = Request::StateWrite {
                    hash: None,
                    confirm: true,
                };
                Some(host.send(&mut fw, r, &mut buf))
            }
            Op::TestHash(b) => {
                let hash = if *b == 0 { new_hash } else { [*b; 32] };
                let r = Request::StateWrite {
                    hash: Some(hash),
                    confirm: false,
                };
                Some(host.send(&mut fw, r, &mut buf))
            }
            Op::BogusStart(len, d) => {
                let r = Request::Upload(Upload {
                    image: 0,
                    off: 0,
                    data: &[],
                    len: Some(*len),
                    sha: Some([*d; 32]),
                    upgrade: false,
                });
                Some(host.send(&mut fw, r, &mut buf))
            }
            Op::BogusChunk(offset, data) => {
                let r = Request::Upload(Upload {
                    image: 0,
                    off: *offset,
                    data,
                    len: None,
                    sha: None,
                    upgrade: false,
                });
                Some(host.send(&mut fw, r, &mut buf))
            }
            Op::Reset => {
                // A flash error here is a cut, handled below.
                let _ = fw.reboot(&mut buf);
                None
            }
            Op::SelfTest => {
                let _ = fw.test_and_confirm(&mut buf, &mut StepClock::default());
                None
            }
            Op::OtherClient => {
                host.client ^= 1;
                None
            }
            Op::Update(w) => Some(host.update(&mut fw, w.bytes(), &mut buf)),
            Op::Cut(k) => {
                fw.flash_mut()
                    .set_power_budget(Some(u64::from(*k) % CUT_RANGE));
                None
            }
            Op::Erase => Some(host.send(&mut fw, Request::Erase { slot: None }, &mut buf)),
        };
        if fw.flash().is_off() {
            // Whatever the firmware answered while the power failed never left it.
            fw = power_on(fw, &mut buf, &expect, &mut run);
            continue;
        }
        if matches!(
            fw.booted().boot,
            Boot::Image {
                sequence: 2,
                confirmed: true,
                ..
            }
        ) {
            expect.new_confirmed = true;
        }
        if let Some(reply) = reply {
            run.replies.push(reply);
        }
        check_pilot(&fw, &buf);
    }

    // A last power cycle (uncut), then the control loop's self-test of a test boot.
    fw.flash_mut().set_power_budget(None);
    let mut fw = Firmware::start(fw.into_flash(), platform, &mut buf).expect("an uncut boot");
    expect.check_boot(&fw, &buf);
    let mut clock = StepClock::default();
    assert_eq!(fw.test_and_confirm(&mut buf, &mut clock), Ok(true));
    check_pilot(&fw, &buf);

    // The host retries, uncut: the update completes (or is refused as stale because
    // the new image runs already).
    let runs_new = fw.booted().sequence() == Some(2);
    let r = Host::default().update(&mut fw, new_image(), &mut buf);
    if runs_new {
        assert_eq!(
            r,
            Got::Err(hwirl_core::wire::smp::rc::EACCESSDENIED),
            "stale"
        );
    } else {
        assert_eq!(r, Got::Ok, "the retried update");
    }
    let fw = Firmware::start(fw.into_flash(), platform, &mut buf).expect("boot after the retry");
    assert!(
        matches!(
            fw.booted().boot,
            Boot::Image {
                sequence: 2,
                confirmed: true,
                ..
            }
        ),
        "{:?}",
        fw.booted().boot
    );
    check_pilot(&fw, &buf);
    run
}
