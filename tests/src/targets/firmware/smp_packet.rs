//! [`smp_packet`](super::smp_packet): arbitrary bytes as one SMP datagram (UDP) -> the CBOR
//! request and response decoders and the firmware. Its seeds in `fuzz/corpus/smp_packet/`
//! are datagrams recorded from a real smpmgr 0.19.1 session against `hwirl-fw serve --udp`
//! (upgrade, image state-read, state-write --confirm, os echo, image erase, os reset), with
//! images signed by the development key the targets' firmware checks against.

use super::*;

/// Arbitrary bytes as one datagram. Never a panic, and:
///
/// * a packet that decodes as a request (or as a response) re-encodes to a packet that
///   decodes to the same message;
/// * the firmware (on a flash holding the old image) answers a request with a response
///   that decodes and carries the request's sequence number, and answers neither a
///   response packet (op 1 or 3) nor a packet without a header;
/// * after the answer (and the reset it may ask for), what runs is in the image buffer
///   and validates.
pub fn smp_packet(data: &[u8]) {
    reencodes(data);
    let mut out = vec![0u8; BUF_SIZE];
    let model = Model::from_bits(1);
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let flash = SimFlash::<4>::from_bytes(template(model, Base::Old).to_vec(), model.erased, 1);
    let mut fw = Firmware::start(flash, platform(model.erased), &mut buf).expect("boot");
    let mut clock = StepClock::default();
    let a = fw.handle(data, 1, &mut out, &mut buf, &mut clock);
    match Header::decode(data) {
        Ok(h) if h.op.is_response() => {
            assert_eq!(a.len, 0, "a response packet is never answered");
        }
        Ok(h) => {
            let (back, _) = Response::decode(&out[..a.len]).expect("the answer decodes");
            assert_eq!(back.seq, h.seq);
        }
        Err(_) => assert_eq!(a.len, 0, "a packet without a header is not answered"),
    }
    if a.reset {
        fw.reset(&mut buf, &mut clock).expect("an uncut reset");
    }
    booted_image(&fw, &buf);
}
