//! [`ImageVersion`]: MCUboot's image version, `major.minor.revision+build`, as the image
//! header holds it and `imgtool sign --version` writes it.

use core::fmt;

/// An image version (MCUboot's `struct image_version`): shown and parsed as
/// `major.minor.revision+build`, ordered field by field in that order.
///
/// ```
/// use hwirl_core::image::ImageVersion;
///
/// let v = ImageVersion::parse("1.2.3+4").unwrap();
/// assert_eq!(v, ImageVersion::new(1, 2, 3, 4));
/// assert_eq!(ImageVersion::parse("1.2.3").unwrap().to_string(), "1.2.3+0");
/// assert!(ImageVersion::parse("+1.2.3").is_none());
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ImageVersion {
    /// Major version.
    pub major: u8,
    /// Minor version.
    pub minor: u8,
    /// Revision.
    pub revision: u16,
    /// Build number.
    pub build: u32,
}

impl ImageVersion {
    /// The version `major.minor.revision+build`.
    pub const fn new(major: u8, minor: u8, revision: u16, build: u32) -> ImageVersion {
        ImageVersion {
            major,
            minor,
            revision,
            build,
        }
    }

    /// Parse `major[.minor[.revision]][+build]` (as imgtool's `--version` takes it):
    /// decimal digits only, each field within its type; missing fields are 0.
    pub fn parse(text: &str) -> Option<ImageVersion> {
        let (dotted, build) = match text.split_once('+') {
            Some((d, b)) => (d, number(b)?),
            None => (text, 0),
        };
        let mut fields = dotted.split('.');
        let major = u8::try_from(number(fields.next()?)?).ok()?;
        let minor = fields.next().map_or(Some(0), number)?;
        let revision = fields.next().map_or(Some(0), number)?;
        if fields.next().is_some() {
            return None;
        }
        Some(ImageVersion {
            major,
            minor: u8::try_from(minor).ok()?,
            revision: u16::try_from(revision).ok()?,
            build,
        })
    }
}

/// A decimal number of 1..=10 ASCII digits that fits a u32 (no sign, no spaces).
fn number(text: &str) -> Option<u32> {
    if text.is_empty() || text.len() > 10 || !text.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    text.parse().ok()
}

impl fmt::Display for ImageVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}.{}.{}+{}",
            self.major, self.minor, self.revision, self.build
        )
    }
}
