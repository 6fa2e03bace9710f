//! What the firmware pays per control step and at boot, through its own code paths:
//! the lookup of the booted pilot, a whole control step, and boot selection from flash
//! (reading the records and images, validating each committed image in full: CRC,
//! Ed25519 `verify_strict`, contents).
//!
//! `cargo bench -p hwirl-fw --bench firmware`; the figures are recorded in BENCHMARKS.md.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use hwirl_core::highway::{STATES, State, TrafficModel};
use hwirl_core::image::{
    EXAMPLE_SECRET_KEY, ImageBuilder, MAX_IMAGE_LEN, POLICY_IMAGE_LEN, SigningKey,
};
use hwirl_core::simulator::Rng;
use hwirl_core::style::{Policy, Style};
use hwirl_core::table::PackedPolicy;
use hwirl_core::wire::image_digest;
use hwirl_core::wire::smp::{BUF_SIZE, Request, Upload};
use hwirl_fw::boot::{Platform, boot};
use hwirl_fw::control::Controller;
use hwirl_fw::firmware::Firmware;
use hwirl_fw::layout::FLASH_LEN;
use hwirl_fw::sim::flash::SimFlash;
use hwirl_fw::sim::pty::StdClock;

fn image(style: Style, sequence: u32) -> Vec<u8> {
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let mut buf = vec![0u8; POLICY_IMAGE_LEN];
    ImageBuilder::new(&PackedPolicy::from_policy(&style))
        .style(style.name())
        .sequence(sequence)
        .write_signed(&mut buf, &key)
        .unwrap();
    buf
}

/// A flash with `images` flashed one after the other through the protocol (each
/// confirmed by its self-test).
fn flashed(images: &[Vec<u8>]) -> Vec<u8> {
    let platform = Platform {
        key: hwirl_core::image::example_public_key(),
        erased: 0xff,
    };
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let mut fw = Firmware::start(
        SimFlash::<4>::in_memory(FLASH_LEN, 0xff, 1),
        platform,
        &mut buf,
    )
    .unwrap();
    let mut clock = StdClock::new();
    let mut out = vec![0u8; BUF_SIZE];
    let mut packet = vec![0u8; BUF_SIZE];
    for img in images {
        for (i, c) in img.chunks(1024).enumerate() {
            let first = i == 0;
            let u = Upload {
                image: 0,
                off: (i * 1024) as u32,
                data: c,
                len: first.then_some(img.len() as u32),
                sha: first.then(|| image_digest(img)),
                upgrade: false,
            };
            let n = Request::Upload(u).encode(i as u8, &mut packet).unwrap();
            fw.handle(&packet[..n], 1, &mut out, &mut buf, &mut clock);
        }
        fw.reset(&mut buf, &mut clock).unwrap();
    }
    fw.into_flash().contents().to_vec()
}

fn lookup(c: &mut Criterion) {
    let contents = flashed(&[image(Style::LM3, 1)]);
    let platform = Platform {
        key: hwirl_core::image::example_public_key(),
        erased: 0xff,
    };
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let fw = Firmware::start(
        SimFlash::<4>::from_bytes(contents, 0xff, 1),
        platform,
        &mut buf,
    )
    .unwrap();
    let pilot = fw.pilot(&buf);
    let mut rng = Rng::new(1);
    let states: Vec<State> = (0..4096)
        .map(|_| State::from_index(rng.below(STATES as u32) as u16).unwrap())
        .collect();
    let mut g = c.benchmark_group("firmware");
    g.throughput(Throughput::Elements(1));
    let mut i = 0usize;
    g.bench_function("lookup_per_control_step", |b| {
        b.iter(|| {
            i = (i + 1) & 4095;
            black_box(pilot.action(black_box(states[i])))
        })
    });
    let mut controller = Controller::new(pilot, TrafficModel::DEFAULT, 7);
    g.bench_function("control_step_policy_only", |b| {
        b.iter(|| black_box(controller.step()))
    });
    g.finish();
}

fn boot_time(c: &mut Criterion) {
    let platform = Platform {
        key: hwirl_core::image::example_public_key(),
        erased: 0xff,
    };
    let one = flashed(&[image(Style::LM3, 1)]);
    let two = flashed(&[image(Style::LM3, 1), image(Style::MN, 2)]);
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let mut g = c.benchmark_group("boot");
    for (name, contents) in [
        ("one_policy_only_slot", one),
        ("two_policy_only_slots", two),
    ] {
        let mut flash = SimFlash::<4>::from_bytes(contents, 0xff, 1);
        g.bench_function(name, |b| {
            b.iter(|| black_box(boot(&mut flash, &platform, &mut buf).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, lookup, boot_time);
criterion_main!(benches);
