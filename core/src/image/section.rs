//! The section table's entries: what a section holds ([`SectionKind`]), where it lies
//! ([`Section`]), and the fixed part of a projection section ([`ProjectionLayout`]).

/// What a section holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum SectionKind {
    /// The packed policy (required, first).
    Policy = 1,
    /// The quantized feature projection (optional).
    Projection = 2,
    /// The quantized reward (optional, last).
    Reward = 3,
}

impl SectionKind {
    /// The kind with byte `b`, or `None`.
    pub const fn from_byte(b: u8) -> Option<SectionKind> {
        match b {
            1 => Some(SectionKind::Policy),
            2 => Some(SectionKind::Projection),
            3 => Some(SectionKind::Reward),
            _ => None,
        }
    }

    /// The kind's byte in the section table.
    pub const fn byte(self) -> u8 {
        self as u8
    }

    /// Lower-case name: "policy", "projection", "reward".
    pub const fn name(self) -> &'static str {
        match self {
            SectionKind::Policy => "policy",
            SectionKind::Projection => "projection",
            SectionKind::Reward => "reward",
        }
    }
}

/// One entry of the section table, checked to lie within the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Section {
    pub(super) kind: SectionKind,
    pub(super) encoding: u8,
    pub(super) offset: u32,
    pub(super) len: u32,
}

impl Section {
    /// What the section holds.
    pub const fn kind(&self) -> SectionKind {
        self.kind
    }

    /// The encoding byte (policy: 1 with the training traffic; projection: 0 dense, 1
    /// sparse; reward: 1 with its discount and form).
    pub const fn encoding(&self) -> u8 {
        self.encoding
    }

    /// Offset of the section's first byte from the start of the payload (the MCUboot body).
    pub const fn offset(&self) -> u32 {
        self.offset
    }

    /// The section's length in bytes.
    pub const fn len(&self) -> u32 {
        self.len
    }

    /// Whether the section is empty (never, in a valid image).
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The section's bytes within `payload` (empty if out of range: never, once checked).
    pub(super) fn bytes<'a>(&self, payload: &'a [u8]) -> &'a [u8] {
        let start = self.offset as usize;
        payload
            .get(start..start.saturating_add(self.len as usize))
            .unwrap_or(&[])
    }
}

/// The fixed part of a projection section, as read by [`PayloadHeader::read`](super::PayloadHeader::read).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProjectionLayout {
    /// Number of abstract features, `1..=16`.
    pub d: u8,
    /// Whether importance rating was used (sqrt(ev) is stored).
    pub importance: bool,
    /// Whether `E` is stored sparsely.
    pub sparse: bool,
    /// Number of pairs with stored codes (25000 when dense).
    pub stored_pairs: u32,
}
