//! [`frame_decode`](super::frame_decode): arbitrary bytes -> SMP serial frames and packets,
//! the firmware's serial endpoint (in fuzzer-chosen chunk sizes) and its answer to the
//! bytes as one UDP datagram.

use super::*;

/// A serial port that delivers `input` in chunks of the given sizes (a size of 0 is a
/// poll on which nothing arrived) and records what the firmware sends.
#[derive(Debug)]
struct ChunkedSerial<'a> {
    input: &'a [u8],
    sizes: &'a [usize],
    turn: usize,
    output: Vec<u8>,
}

impl Serial for ChunkedSerial<'_> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, SerialError> {
        let size = self.sizes[self.turn % self.sizes.len()];
        self.turn = self.turn.wrapping_add(1);
        let n = size.min(buf.len()).min(self.input.len());
        let (head, rest) = self.input.split_at(n);
        buf[..n].copy_from_slice(head);
        self.input = rest;
        Ok(n)
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), SerialError> {
        self.output.extend_from_slice(bytes);
        Ok(())
    }
}

/// What [`frame_decode`] saw: for tests that check a seed still means what it meant.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameRun {
    /// Serial frames in the stream (valid or not).
    pub frames: usize,
    /// Of those, packets that decode as requests.
    pub requests: usize,
    /// Of those, packets that decode as responses.
    pub responses: usize,
    /// What the firmware runs at the end.
    pub booted: Boot,
}

/// The layout of a [`frame_decode`] input.
///
/// Byte 0: bits 0-2: number of chunk sizes minus one; bits 3-5: the flash model
/// ([`Model::from_bits`]); bits 6-7: the flash the firmware boots from (0 erased, 1 the old
/// image, 2-3 the old and the new image). Then the chunk sizes, one byte each (0: a poll
/// on which nothing arrives), used in turn; then the byte stream.
pub fn frame_input(model: Model, base: Base, sizes: &[u8], stream: &[u8]) -> Vec<u8> {
    assert!((1..=8).contains(&sizes.len()));
    let base = match base {
        Base::Erased => 0,
        Base::Old => 1,
        Base::OldAndNew => 2,
    };
    let mut out = vec![(sizes.len() - 1) as u8 | model.bits() << 3 | base << 6];
    out.extend_from_slice(sizes);
    out.extend_from_slice(stream);
    out
}

/// Arbitrary bytes -> SMP serial framing, SMP packets and the firmware (layout:
/// [`frame_input`]). Never a panic or a hang, and:
///
/// * every serial frame that decodes holds a packet that re-encodes to lines of at most
///   the line length, which decode to the same packet; every packet that decodes as a
///   request (or a response) re-encodes to a packet that decodes to the same message;
/// * the firmware answers every frame whose packet has a header exactly once, in order,
///   with a frame whose packet decodes as a response with the request's sequence number;
/// * after every read, the upload's next expected offset never exceeds its length, the
///   length never exceeds a slot, and the offset is a whole number of flash words (or the
///   end);
/// * the whole input as one UDP datagram is answered with a decodable response (or not
///   at all, without a header);
/// * what the firmware runs at the end is in its image buffer and validates.
pub fn frame_decode(data: &[u8]) {
    frame_run(data);
}

/// [`frame_decode`], returning what it saw.
pub fn frame_run(data: &[u8]) -> FrameRun {
    let mut input = Bytes::new(data);
    let config = input.u8();
    let mut sizes: Vec<usize> = (0..=(config & 7))
        .map(|_| usize::from(input.u8()))
        .collect();
    if sizes.iter().all(|&s| s == 0) {
        sizes[0] = 1;
    }
    let model = Model::from_bits(config >> 3);
    let base = match config >> 6 {
        0 => Base::Erased,
        1 => Base::Old,
        _ => Base::OldAndNew,
    };
    let stream = input.rest();
    let packets = decode_stream(stream);
    let booted = with_write_size!(
        model.write_size,
        serve_stream(model, base, &sizes, stream, &packets)
    );
    let ok = packets.iter().flatten();
    FrameRun {
        frames: packets.len(),
        requests: ok.clone().filter(|p| Request::decode(p).is_ok()).count(),
        responses: ok.filter(|p| Response::decode(p).is_ok()).count(),
        booted,
    }
}

/// A decoded frame: its packet, or the header of one over the buffer, or nothing.
type Frame = Result<Vec<u8>, Option<[u8; HEADER_LEN]>>;

/// The serial frames of `stream`, each checked to re-encode (see [`frame_decode`]).
fn decode_stream(stream: &[u8]) -> Vec<Frame> {
    let mut decoder = SerialDecoder::new();
    let frames: Vec<Frame> = stream
        .iter()
        .filter_map(|&b| {
            decoder.push(b).map(|r| {
                r.map(<[u8]>::to_vec).map_err(|e| match e {
                    FrameError::TooLong { header } => Some(header),
                    _ => None,
                })
            })
        })
        .collect();
    for packet in frames.iter().flatten() {
        let mut wire = Vec::new();
        encode_frame(packet, &mut |line: &[u8]| {
            assert!(line.len() <= hwirl_core::wire::serial::LINE_LEN);
            wire.extend_from_slice(line);
            Ok::<(), ()>(())
        })
        .expect("a decoded packet re-encodes");
        let mut d = SerialDecoder::new();
        let back: Vec<Vec<u8>> = wire
            .iter()
            .filter_map(|&b| d.push(b).and_then(|r| r.ok().map(<[u8]>::to_vec)))
            .collect();
        assert_eq!(back, std::slice::from_ref(packet));
        reencodes(packet);
    }
    frames
}

fn serve_stream<const W: usize>(
    model: Model,
    base: Base,
    sizes: &[usize],
    stream: &[u8],
    packets: &[Frame],
) -> Boot {
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let flash = SimFlash::<W>::from_bytes(template(model, base).to_vec(), model.erased, 1);
    let mut fw = Firmware::start(flash, platform(model.erased), &mut buf).expect("boot");
    let mut serial = ChunkedSerial {
        input: stream,
        sizes,
        turn: 0,
        output: Vec::new(),
    };
    let mut clock = StepClock::default();
    let mut endpoint = Box::new(SerialEndpoint::new());
    while !serial.input.is_empty() {
        endpoint
            .poll(&mut fw, &mut serial, &mut buf, &mut clock)
            .expect("this serial port never fails");
        if let Some(s) = fw.session() {
            assert!(s.next <= s.len, "{s:?}");
            assert!(s.len as usize <= SLOT_LEN.min(MAX_IMAGE_LEN), "{s:?}");
            assert!(
                (s.next as usize).is_multiple_of(W) || s.next == s.len,
                "{s:?}"
            );
        }
    }
    let mut decoder = SerialDecoder::new();
    let answers: Vec<Vec<u8>> = serial
        .output
        .iter()
        .filter_map(|&b| {
            decoder
                .push(b)
                .map(|r| r.expect("the firmware sends only valid frames").to_vec())
        })
        .collect();
    // Every request is answered (one over the buffer with EMSGSIZE); no response is.
    let asked: Vec<Header> = packets
        .iter()
        .filter_map(|p| match p {
            Ok(p) => Header::decode(p).ok(),
            Err(Some(header)) => Header::decode(header).ok(),
            Err(None) => None,
        })
        .filter(|h| !h.op.is_response())
        .collect();
    assert_eq!(
        answers.len(),
        asked.len(),
        "one answer per request packet with a header"
    );
    for (request, answer) in asked.iter().zip(&answers) {
        let (h, _) = Response::decode(answer).expect("every answer decodes");
        assert_eq!(h.seq, request.seq);
    }
    // The whole input as one datagram.
    let mut out = vec![0u8; BUF_SIZE];
    let a = fw.handle(stream, 7, &mut out, &mut buf, &mut clock);
    if a.len > 0 {
        Response::decode(&out[..a.len]).expect("the datagram's answer decodes");
    }
    if a.reset {
        fw.reset(&mut buf, &mut clock).expect("an uncut reset");
    }
    booted_image(&fw, &buf);
    fw.booted().boot.clone()
}
