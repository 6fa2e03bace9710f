//! The seed corpus of the firmware targets, as it is made: `fuzz/corpus/frame_decode/`
//! holds SMP serial streams of real updates: the packets `hwirl flash`'s requests are made
//! of (the core's SMP types, which smpmgr's packets decode to; `.ci/smp.sh` runs smpmgr
//! itself against the firmware) and the firmware's answers, framed as on a serial line;
//! `fuzz/corpus/boot_from_flash/` holds the record and slot bytes of flashes left by real
//! updates, finished or cut; `fuzz/corpus/flash_session/` holds updates with cuts at the
//! interesting points (erase, image, commit record, attempt and confirm flags).
//!
//! Regenerate with
//! `cargo test -p hwirl-tests --test fuzz_corpus -- --ignored write_the_firmware_seed_corpus`.

use std::path::Path;

use hwirl_core::wire::Boot;
use hwirl_core::wire::serial::encode_frame;
use hwirl_fw::sim::flash::SimFlash;

use super::firmware::{
    Base, Host, Model, Op, REPAIR_IMAGES, RESEAL_RECORDS, Which, boot_input, frame_input,
    new_image, old_image, platform, session_input, template, window_of,
};

/// One seed file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Seed {
    /// The fuzz target (a folder of `fuzz/corpus/`).
    pub target: &'static str,
    /// The file name.
    pub name: String,
    /// The contents.
    pub bytes: Vec<u8>,
}

/// What one update sent over a serial line, each way.
#[derive(Debug)]
pub struct Recorded {
    /// Host to firmware: request frames.
    pub requests: Vec<u8>,
    /// Firmware to host: answer frames.
    pub responses: Vec<u8>,
    /// What ran after the update.
    pub outcome: Boot,
}

fn framed(packets: impl Iterator<Item = Vec<u8>>) -> Vec<u8> {
    let mut out = Vec::new();
    for p in packets.filter(|p| !p.is_empty()) {
        encode_frame(&p, &mut |line: &[u8]| {
            out.extend_from_slice(line);
            Ok::<(), ()>(())
        })
        .expect("a packet fits a frame");
    }
    out
}

/// Update the firmware whose flash starts as `contents` (write size 4, erased 0xFF: the
/// simulator's defaults) with `image`, recording the packets both ways as serial frames.
pub fn record_update(contents: &[u8], image: &[u8]) -> Recorded {
    let model = Model::from_bits(1);
    let mut buf = vec![0u8; hwirl_core::image::MAX_IMAGE_LEN];
    let flash = SimFlash::<4>::from_bytes(contents.to_vec(), model.erased, 5);
    let mut fw =
        hwirl_fw::firmware::Firmware::start(flash, platform(model.erased), &mut buf).expect("boot");
    let mut host = Host::default();
    // A refused update (the stale one) is recorded as it happened.
    host.update(&mut fw, image, &mut buf);
    host.send(&mut fw, hwirl_core::wire::smp::Request::StateRead, &mut buf);
    Recorded {
        requests: framed(host.record.iter().map(|(q, _)| q.clone())),
        responses: framed(host.record.iter().map(|(_, a)| a.clone())),
        outcome: fw.booted().boot.clone(),
    }
}

/// The flash after a real update of the new image onto the old one (write size 4, erased
/// 0xFF), with the power cut after `cut` byte operations (`None`: uncut).
pub fn cut_update(cut: Option<u64>) -> Vec<u8> {
    let model = Model::from_bits(1);
    let mut buf = vec![0u8; hwirl_core::image::MAX_IMAGE_LEN];
    let flash = SimFlash::<4>::from_bytes(template(model, Base::Old).to_vec(), model.erased, 5);
    let mut fw =
        hwirl_fw::firmware::Firmware::start(flash, platform(model.erased), &mut buf).expect("boot");
    fw.flash_mut().set_power_budget(cut);
    let mut host = Host::default();
    host.update(&mut fw, new_image(), &mut buf);
    // The new image is confirmed by the control loop's self-test after the reset.
    let mut flash = fw.into_flash();
    flash.power_on();
    flash.contents().to_vec()
}

/// Byte operations of the uncut update of [`cut_update`], by phase: erasing the record
/// sector and the image's sector (8,192), the image (1,680), the commit record (32), the
/// test flag the reset right after the upload writes, the attempt and confirm flags of the
/// test boot (8 each), the security counter's raise (4,096 + 24).
pub const CUT_POINTS: [(&str, u16); 11] = [
    ("erase-record", 2_000),
    ("erase-slot", 6_000),
    ("image-first-chunk", 8_300),
    ("image-last-word", 9_978),
    ("commit-torn", 9_998),
    ("after-commit", 10_012),
    ("test-torn", 10_017),
    ("attempt-torn", 10_025),
    ("confirm-torn", 10_033),
    ("counter-erase", 12_000),
    ("counter-torn", 14_140),
];

/// Every seed of the firmware targets.
pub fn firmware_seeds() -> Vec<Seed> {
    let mut seeds = recorded_seeds();
    seeds.extend(built_seeds());
    seeds
}

fn adder(seeds: &mut Vec<Seed>) -> impl FnMut(&'static str, String, Vec<u8>) + '_ {
    |target, name, bytes| {
        seeds.push(Seed {
            target,
            name,
            bytes,
        })
    }
}

/// The seeds of `frame_decode`: serial streams of real updates (deterministic).
pub fn recorded_seeds() -> Vec<Seed> {
    let mut seeds = Vec::new();
    let mut add = adder(&mut seeds);
    let m4 = Model::from_bits(1);

    // frame_decode: recorded streams.
    let onto_erased = record_update(template(m4, Base::Erased), new_image());
    let onto_old = record_update(template(m4, Base::Old), new_image());
    let stale = record_update(template(m4, Base::OldAndNew), old_image());
    let fd = "frame_decode";
    add(
        fd,
        "update-onto-erased".into(),
        frame_input(m4, Base::Erased, &[255], &onto_erased.requests),
    );
    add(
        fd,
        "update-onto-old-varied-chunks".into(),
        frame_input(m4, Base::Old, &[7, 64, 1, 200], &onto_old.requests),
    );
    add(
        fd,
        "stale-update".into(),
        frame_input(m4, Base::OldAndNew, &[128], &stale.requests),
    );
    add(
        fd,
        "responses".into(),
        frame_input(m4, Base::Erased, &[255], &onto_old.responses),
    );
    add(
        fd,
        "update-write-size-8-erased-00".into(),
        frame_input(
            Model::from_bits(2 | 4),
            Base::Erased,
            &[31],
            &onto_erased.requests,
        ),
    );
    let mut damaged = onto_old.requests.clone();
    for i in [5, 600, 1200] {
        if let Some(b) = damaged.get_mut(i) {
            *b ^= 0x21;
        }
    }
    if let Some(at) = damaged.iter().rposition(|&b| b == b'\n') {
        damaged.remove(at);
    }
    add(
        fd,
        "damaged-with-idle-polls".into(),
        frame_input(m4, Base::Old, &[0, 13], &damaged),
    );

    // The datagrams of the real smpmgr session (committed in fuzz/corpus/smp_packet/),
    // framed as on a serial line.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus/smp_packet");
    let mut recorded: Vec<_> = std::fs::read_dir(&dir)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    recorded.retain(|p| {
        p.file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with("smpmgr-"))
    });
    recorded.sort();
    let packets = recorded
        .iter()
        .map(|p| std::fs::read(p).expect("a recorded datagram"));
    add(
        fd,
        "smpmgr-session-as-serial".into(),
        frame_input(m4, Base::Erased, &[127, 3], &framed(packets)),
    );

    drop(add);
    seeds
}

/// The seeds of `boot_from_flash` and `flash_session`: deterministic.
pub fn built_seeds() -> Vec<Seed> {
    let mut seeds = Vec::new();
    let mut add = adder(&mut seeds);
    let m4 = Model::from_bits(1);

    // boot_from_flash: record and slot bytes of real updates.
    let bf = "boot_from_flash";
    for (i, model) in Model::ALL.into_iter().enumerate() {
        let both = window_of(template(model, Base::OldAndNew));
        add(
            bf,
            format!("old-and-new-{i}"),
            boot_input(model, Base::Erased, 0, &both),
        );
    }
    for (name, cut) in CUT_POINTS {
        let contents = cut_update(Some(u64::from(cut)));
        add(
            bf,
            format!("cut-{name}"),
            boot_input(m4, Base::Erased, 0, &window_of(&contents)),
        );
    }
    let mut tampered = window_of(&cut_update(None));
    let b = 2 * super::firmware::RECORD_WINDOW + super::firmware::SLOT_WINDOW;
    tampered[b + 300] ^= 0x01;
    add(
        bf,
        "tampered-resealed".into(),
        boot_input(m4, Base::Erased, REPAIR_IMAGES | RESEAL_RECORDS, &tampered),
    );

    // flash_session: updates with cuts, a stale update, and the other models.
    let fs = "flash_session";
    add(
        fs,
        "update-uncut".into(),
        session_input(m4, true, None, &[Op::Update(Which::New)]),
    );
    for (name, cut) in CUT_POINTS {
        add(
            fs,
            format!("update-cut-{name}"),
            session_input(m4, true, Some(cut), &[Op::Update(Which::New)]),
        );
    }
    add(
        fs,
        "update-then-stale-old".into(),
        session_input(
            m4,
            true,
            None,
            &[
                Op::Update(Which::New),
                Op::Update(Which::Old),
                Op::StateRead,
            ],
        ),
    );
    add(
        fs,
        "pending-then-update-before-self-test".into(),
        session_input(
            m4,
            true,
            Some(CUT_POINTS[6].1),
            &[
                Op::Update(Which::New),
                Op::StateRead,
                Op::Cut(7_000),
                Op::Start(Which::New),
                Op::NextChunk(Which::New),
            ],
        ),
    );
    add(
        fs,
        "step-by-step-resume".into(),
        session_input(
            m4,
            true,
            None,
            &[
                Op::StateRead,
                Op::Start(Which::New),
                Op::ChunkAt(Which::New, 100, 300),
                Op::OtherClient,
                Op::NextChunk(Which::New),
                Op::OtherClient,
                Op::Start(Which::New),
                Op::NextChunk(Which::New),
                Op::TestHash(0),
                Op::Reset,
                Op::ConfirmRunning,
                Op::Erase,
                Op::SelfTest,
                Op::StateRead,
            ],
        ),
    );
    add(
        fs,
        "bogus-commands".into(),
        session_input(
            m4,
            false,
            None,
            &[
                Op::TestHash(7),
                Op::StateRead,
                Op::BogusStart(70_000, 3),
                Op::BogusChunk(0, vec![0xa5; 64]),
                Op::ConfirmNew,
                Op::Update(Which::New),
                Op::ConfirmNew,
            ],
        ),
    );
    for (i, model) in Model::ALL.into_iter().enumerate() {
        add(
            fs,
            format!("update-commit-torn-model-{i}"),
            session_input(
                model,
                true,
                Some(CUT_POINTS[4].1),
                &[Op::Update(Which::New)],
            ),
        );
    }
    drop(add);
    seeds
}

/// Write [`firmware_seeds`] into `corpus/<target>/<name>`.
///
/// # Panics
/// A file cannot be written.
pub fn write_seeds(corpus: &Path) {
    for seed in firmware_seeds() {
        let dir = corpus.join(seed.target);
        std::fs::create_dir_all(&dir).expect("corpus folder");
        std::fs::write(dir.join(&seed.name), &seed.bytes).expect("seed file");
    }
}
