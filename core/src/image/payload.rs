//! The hwirl payload (the MCUboot image body): its header and section table
//! ([`PayloadHeader::read`]), which check the magic, version, MDP shape, the section
//! table and the section bounds, but not the section contents.

use super::layout::{self, array, encoding, u8_at, u16_at, u32_at};
use super::{
    FINGERPRINT_LEN, ImageError, MAGIC, MAX_SECTIONS, PAYLOAD_HEADER_LEN, POLICY_TRAFFIC_LEN,
    PROJECTION_FIXED_LEN, ProjectionLayout, REWARD_LEN, REWARD_ORIGIN_SECTION_LEN, STYLE_NAME_LEN,
    Section, SectionKind, VERSION, projection_len, sparse_is_smaller,
};
use crate::highway::{ACTIONS, GRIDS, LANES, PAIRS, ROAD_LANES, STATES};
use crate::projection::MAX_FEATURES;
use crate::table::POLICY_LEN;

/// The checked header of a hwirl payload: magic, version, shape, section table and
/// bounds, without the section contents.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PayloadHeader {
    version: u16,
    style: [u8; STYLE_NAME_LEN],
    fingerprint: [u8; FINGERPRINT_LEN],
    sections: [Option<Section>; MAX_SECTIONS],
    projection: Option<ProjectionLayout>,
}

impl PayloadHeader {
    /// Read and check the payload `bytes` (the MCUboot body), stopping at the first
    /// failure: magic, version, shape, then the section table and the section bounds.
    pub fn read(bytes: &[u8]) -> Result<PayloadHeader, ImageError> {
        if bytes.len() < PAYLOAD_HEADER_LEN || array::<4>(bytes, layout::MAGIC) != MAGIC {
            return Err(ImageError::PayloadMagic);
        }
        // The version fixes the layout of everything after it.
        let version = u16_at(bytes, layout::VERSION);
        if version != VERSION {
            return Err(ImageError::Version { found: version });
        }
        let shape_ok = usize::from(u8_at(bytes, layout::LANES)) == LANES
            && usize::from(u8_at(bytes, layout::ROAD_LANES)) == ROAD_LANES
            && usize::from(u8_at(bytes, layout::GRIDS)) == GRIDS
            && usize::from(u8_at(bytes, layout::ACTIONS)) == ACTIONS
            && usize::from(u16_at(bytes, layout::STATES)) == STATES
            && usize::from(u16_at(bytes, layout::PAIRS)) == PAIRS;
        if !shape_ok {
            return Err(ImageError::Shape);
        }
        let (sections, projection) = read_sections(bytes)?;
        Ok(PayloadHeader {
            version,
            style: array(bytes, layout::STYLE),
            fingerprint: array(bytes, layout::FINGERPRINT),
            sections,
            projection,
        })
    }

    /// The payload format version.
    pub const fn version(&self) -> u16 {
        self.version
    }

    /// The raw style name field (not yet checked to be ASCII).
    pub const fn style_bytes(&self) -> &[u8; STYLE_NAME_LEN] {
        &self.style
    }

    /// The training fingerprint.
    pub const fn fingerprint(&self) -> &[u8; FINGERPRINT_LEN] {
        &self.fingerprint
    }

    /// The sections in payload order.
    pub fn sections(&self) -> impl Iterator<Item = Section> + '_ {
        self.sections.iter().flatten().copied()
    }

    /// The section of `kind`, if the payload has one.
    pub fn section(&self, kind: SectionKind) -> Option<Section> {
        self.sections().find(|s| s.kind == kind)
    }

    /// The projection's fixed part, if the payload has a projection.
    pub const fn projection(&self) -> Option<ProjectionLayout> {
        self.projection
    }
}

type SectionTable = ([Option<Section>; MAX_SECTIONS], Option<ProjectionLayout>);

/// Parse the section table and check that the sections tile the payload after its
/// header, each with the length its kind requires.
fn read_sections(bytes: &[u8]) -> Result<SectionTable, ImageError> {
    let count = usize::from(u8_at(bytes, layout::SECTION_COUNT));
    if !(1..=MAX_SECTIONS).contains(&count) || u8_at(bytes, layout::RESERVED) != 0 {
        return Err(ImageError::SectionTable);
    }
    let entry = |i: usize| -> [u8; layout::ENTRY_LEN] {
        array(
            bytes,
            layout::SECTION_TABLE.saturating_add(i.saturating_mul(layout::ENTRY_LEN)),
        )
    };
    // Table structure first, then bounds, so a bad table is reported as such.
    let mut previous = 0u8;
    for i in 0..MAX_SECTIONS {
        let e = entry(i);
        if i >= count {
            if e != [0; layout::ENTRY_LEN] {
                return Err(ImageError::SectionTable);
            }
            continue;
        }
        let kind_byte = u8_at(&e, layout::ENTRY_KIND);
        let Some(kind) = SectionKind::from_byte(kind_byte) else {
            return Err(ImageError::SectionTable);
        };
        let first_is_policy = i != 0 || kind == SectionKind::Policy;
        let encoding_known = match kind {
            SectionKind::Policy => matches!(
                u8_at(&e, layout::ENTRY_ENCODING),
                encoding::POLICY_BASE5 | encoding::POLICY_BASE5_TRAFFIC
            ),
            SectionKind::Projection => matches!(
                u8_at(&e, layout::ENTRY_ENCODING),
                encoding::PROJECTION_DENSE | encoding::PROJECTION_SPARSE
            ),
            SectionKind::Reward => matches!(
                u8_at(&e, layout::ENTRY_ENCODING),
                encoding::REWARD_INT16 | encoding::REWARD_INT16_ORIGIN
            ),
        };
        if kind_byte <= previous
            || !first_is_policy
            || !encoding_known
            || u16_at(&e, layout::ENTRY_RESERVED) != 0
        {
            return Err(ImageError::SectionTable);
        }
        previous = kind_byte;
    }
    let mut sections = [None; MAX_SECTIONS];
    let mut projection = None;
    let mut expected = PAYLOAD_HEADER_LEN;
    for (i, slot) in sections.iter_mut().enumerate().take(count) {
        let e = entry(i);
        let kind_byte = u8_at(&e, layout::ENTRY_KIND);
        let kind = SectionKind::from_byte(kind_byte).unwrap_or(SectionKind::Policy);
        let encoding = u8_at(&e, layout::ENTRY_ENCODING);
        let offset = u32_at(&e, layout::ENTRY_OFFSET);
        let len = u32_at(&e, layout::ENTRY_LENGTH);
        let out_of_bounds = ImageError::SectionBounds { kind: kind_byte };
        let start = offset as usize;
        let end = start.saturating_add(len as usize);
        if start != expected || end > bytes.len() {
            return Err(out_of_bounds);
        }
        let required = match kind {
            SectionKind::Policy if encoding == encoding::POLICY_BASE5_TRAFFIC => POLICY_TRAFFIC_LEN,
            SectionKind::Policy => POLICY_LEN,
            SectionKind::Reward if encoding == encoding::REWARD_INT16_ORIGIN => {
                REWARD_ORIGIN_SECTION_LEN
            }
            SectionKind::Reward => REWARD_LEN,
            SectionKind::Projection => {
                let body = bytes.get(start..end).unwrap_or(&[]);
                if body.len() < PROJECTION_FIXED_LEN {
                    return Err(out_of_bounds);
                }
                let p = read_projection_layout(body, encoding)?;
                projection = Some(p);
                projection_len(
                    usize::from(p.d),
                    p.importance,
                    p.sparse,
                    p.stored_pairs as usize,
                )
            }
        };
        if len as usize != required {
            return Err(out_of_bounds);
        }
        *slot = Some(Section {
            kind,
            encoding,
            offset,
            len,
        });
        expected = end;
    }
    if expected != bytes.len() {
        let last = sections
            .iter()
            .flatten()
            .last()
            .map_or(0, |s| s.kind.byte());
        return Err(ImageError::SectionBounds { kind: last });
    }
    Ok((sections, projection))
}

fn read_projection_layout(body: &[u8], encoding: u8) -> Result<ProjectionLayout, ImageError> {
    let d = u8_at(body, layout::PROJ_D);
    if d == 0 || usize::from(d) > MAX_FEATURES {
        return Err(ImageError::FeatureCount { d });
    }
    let flags = u8_at(body, layout::PROJ_FLAGS);
    let sparse = encoding == encoding::PROJECTION_SPARSE;
    let stored_pairs = u32_at(body, layout::PROJ_COUNT);
    let count_ok = if sparse {
        sparse_is_smaller(usize::from(d), stored_pairs as usize)
    } else {
        stored_pairs as usize == PAIRS
    };
    if flags & !layout::FLAG_IMPORTANCE != 0
        || u16_at(body, layout::PROJ_RESERVED) != 0
        || !count_ok
    {
        return Err(ImageError::ProjectionLayout);
    }
    Ok(ProjectionLayout {
        d,
        importance: flags & layout::FLAG_IMPORTANCE != 0,
        sparse,
        stored_pairs,
    })
}
