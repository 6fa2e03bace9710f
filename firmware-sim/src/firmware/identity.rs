//! What SMP calls an image's identity: its hash and version, as `image state-read`
//! reports them.

use hwirl_core::image::ValidImage;
use hwirl_core::wire::Digest;
use hwirl_core::wire::smp::VERSION_LEN;

/// What SMP calls an image's identity: its hash and version.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImageId {
    /// The image hash (`image state-read`'s `hash`, what `state-write` names).
    pub hash: Digest,
    /// The version, `major.minor.revision.build`.
    pub version: heapless::String<VERSION_LEN>,
}

/// The one place that says what an image's SMP hash and version are: MCUboot's image
/// hash (the SHA256 TLV) and the header's version as Zephyr's image manager prints it
/// (`major.minor.revision`, then `.build` when the build number is not 0).
pub fn image_id(image: &ValidImage<'_>) -> ImageId {
    let mut version = heapless::String::new();
    let v = image.version();
    let _ = core::fmt::write(
        &mut Truncate(&mut version),
        format_args!("{}.{}.{}", v.major, v.minor, v.revision),
    );
    if v.build != 0 {
        let _ = core::fmt::write(&mut Truncate(&mut version), format_args!(".{}", v.build));
    }
    ImageId {
        hash: *image.hash(),
        version,
    }
}

/// A `fmt::Write` into a `heapless::String` that keeps what fits.
struct Truncate<'a, const N: usize>(&'a mut heapless::String<N>);

impl<const N: usize> core::fmt::Write for Truncate<'_, N> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for c in s.chars() {
            if self.0.push(c).is_err() {
                break;
            }
        }
        Ok(())
    }
}
