//! The statistics group (group 2), as Zephyr's MCUmgr `stat_mgmt` defines it, and the
//! vehicle's statistics in it: what `smpmgr statistics list` and `smpmgr statistics get
//! NAME` read.
//!
//! | id | request | response |
//! | --- | --- | --- |
//! | 0 group data (read) | `{name: text}` | `{name: text, fields: {text: uint, ...}}` |
//! | 1 list of groups (read) | `{}` | `{stat_list: [text, ...]}` |
//!
//! A name that is no group is answered `MGMT_ERR_ENOENT`. The vehicle's groups are
//! [`GROUPS`]; [`VehicleStats::group`] says which fields each holds. The firmware only
//! fills a [`VehicleStats`].

use super::*;

/// Command ids of the statistics group.
pub mod id {
    /// Read one group's values by its name.
    pub const GROUP_DATA: u8 = 0;
    /// List the groups' names.
    pub const LIST_OF_GROUPS: u8 = 1;
}

/// Most groups a list answer holds.
pub const MAX_GROUPS: usize = 4;

/// Most fields a group holds.
pub const MAX_FIELDS: usize = 12;

/// The names of statistics groups (a list answer).
pub type GroupNames<'a> = heapless::Vec<&'a str, MAX_GROUPS>;

/// One statistics group's values, its fields in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StatGroup<'a> {
    /// The group's name.
    pub name: &'a str,
    /// `(field, value)` pairs.
    pub fields: heapless::Vec<(&'a str, u64), MAX_FIELDS>,
}

/// The group of the drive: `steps`, `collisions`, `off_road_steps` (steps in lanes 0 and
/// 4) and, when the image has a projection, `style_dev_ppm` (the style deviation, in
/// millionths).
pub const DRIVE: &str = "drive";

/// The group of the firmware: `boots`, `refused_uploads`, `security_counter`,
/// `flash_erases` (sector erases since power-on) and `max_sector_erases` (of the sector
/// erased most).
pub const FIRMWARE: &str = "firmware";

/// The group of on-board re-planning: `replans` (plans finished and switched to),
/// `plans_started`, `last_sweeps` (sweeps of the last finished plan) and `planning` (1
/// while a plan is under way), and, while the image re-plans, the traffic estimate per road
/// lane in millionths: `p1_ppm`, `p2_ppm`, `p3_ppm` (arrival) and `v1_ppm`, `v2_ppm`,
/// `v3_ppm` (closing). Without re-planning (an image without a reward, the fallback) the
/// counts are 0 and there is no estimate.
pub const REPLAN: &str = "replan";

/// The vehicle's statistics groups, as a list answer names them.
pub const GROUPS: [&str; 3] = [DRIVE, FIRMWARE, REPLAN];

/// The re-planning values of [`VehicleStats`] (the [`REPLAN`] group).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReplanStats {
    /// Plans finished and switched to since the last boot.
    pub replans: u64,
    /// Plans started since the last boot (one may be under way).
    pub plans_started: u64,
    /// Sweeps of the last finished plan (0 before one finished).
    pub last_sweeps: u64,
    /// Whether a plan is under way.
    pub planning: bool,
    /// The traffic estimate, per road lane `[arrival, closing]` in millionths (`None`:
    /// the image does not re-plan).
    pub estimate_ppm: Option<[[u32; 2]; 3]>,
}

/// The values of the vehicle's statistics (counts since power-on unless said).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct VehicleStats {
    /// Control steps driven.
    pub steps: u64,
    /// Steps that arrived in a collision.
    pub collisions: u64,
    /// Steps off-road (lanes 0 and 4).
    pub off_road_steps: u64,
    /// The style deviation in millionths (`None`: no projection in the image).
    pub style_dev_ppm: Option<u64>,
    /// Boots (the power-on and every reset).
    pub boots: u64,
    /// Upload chunks refused.
    pub refused_uploads: u64,
    /// The persistent security counter.
    pub security_counter: u64,
    /// Sector erases.
    pub flash_erases: u64,
    /// Erases of the sector erased most.
    pub max_sector_erases: u64,
    /// On-board re-planning.
    pub replan: ReplanStats,
}

impl VehicleStats {
    /// The group called `name` with its values, or `None` when there is none.
    pub fn group<'a>(&self, name: &str) -> Option<StatGroup<'a>> {
        let r = &self.replan;
        let est = |lane: usize, k: usize| {
            r.estimate_ppm
                .and_then(|e| e.get(lane).and_then(|l| l.get(k)).copied())
                .map(u64::from)
        };
        let (name, values): (&'a str, &[(&'a str, Option<u64>)]) = match name {
            DRIVE => (
                DRIVE,
                &[
                    ("steps", Some(self.steps)),
                    ("collisions", Some(self.collisions)),
                    ("off_road_steps", Some(self.off_road_steps)),
                    ("style_dev_ppm", self.style_dev_ppm),
                ],
            ),
            FIRMWARE => (
                FIRMWARE,
                &[
                    ("boots", Some(self.boots)),
                    ("refused_uploads", Some(self.refused_uploads)),
                    ("security_counter", Some(self.security_counter)),
                    ("flash_erases", Some(self.flash_erases)),
                    ("max_sector_erases", Some(self.max_sector_erases)),
                ],
            ),
            REPLAN => (
                REPLAN,
                &[
                    ("replans", Some(r.replans)),
                    ("plans_started", Some(r.plans_started)),
                    ("last_sweeps", Some(r.last_sweeps)),
                    ("planning", Some(u64::from(r.planning))),
                    ("p1_ppm", est(0, 0)),
                    ("p2_ppm", est(1, 0)),
                    ("p3_ppm", est(2, 0)),
                    ("v1_ppm", est(0, 1)),
                    ("v2_ppm", est(1, 1)),
                    ("v3_ppm", est(2, 1)),
                ],
            ),
            _ => return None,
        };
        let mut fields = heapless::Vec::new();
        for &(field, value) in values {
            if let Some(v) = value {
                // At most ten fields: within `MAX_FIELDS`.
                let _ = fields.push((field, v));
            }
        }
        Some(StatGroup { name, fields })
    }
}

/// Decode a list answer's `stat_list`.
pub(super) fn group_names<'b>(
    d: &mut Decoder<'b>,
) -> Result<GroupNames<'b>, minicbor::decode::Error> {
    let n = d
        .array()?
        .ok_or_else(|| minicbor::decode::Error::message("indefinite array"))?;
    let mut names = GroupNames::new();
    for _ in 0..n {
        names
            .push(d.str()?)
            .map_err(|_| minicbor::decode::Error::message("too many groups"))?;
    }
    Ok(names)
}

/// Decode a group data answer's `fields`.
pub(super) fn group_fields<'b>(
    d: &mut Decoder<'b>,
) -> Result<heapless::Vec<(&'b str, u64), MAX_FIELDS>, minicbor::decode::Error> {
    let n = d
        .map()?
        .ok_or_else(|| minicbor::decode::Error::message("indefinite map"))?;
    let mut fields = heapless::Vec::new();
    for _ in 0..n {
        let key = d.str()?;
        fields
            .push((key, d.u64()?))
            .map_err(|_| minicbor::decode::Error::message("too many fields"))?;
    }
    Ok(fields)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bytes smpclient 7.3 sends for `statistics list` and `statistics get drive`
    /// (SMP v2 read, group 2; cbor2's maps), and the answers round trip with the fields
    /// in order.
    #[test]
    fn statistics_requests_decode_and_answers_round_trip() {
        let list = [0x08, 0, 0, 1, 0, 2, 3, 1, 0xa0];
        assert_eq!(Request::decode(&list).unwrap().1, Request::StatList);
        let get = [
            0x08, 0, 0, 12, 0, 2, 4, 0, 0xa1, 0x64, b'n', b'a', b'm', b'e', 0x65, b'd', b'r', b'i',
            b'v', b'e',
        ];
        let (h, r) = Request::decode(&get).unwrap();
        assert_eq!(r, Request::StatGroup { name: "drive" });
        let mut buf = [0u8; 256];
        let n = Request::StatGroup { name: "drive" }
            .encode(4, &mut buf)
            .unwrap();
        assert_eq!(&buf[..n], &get);

        let stats = VehicleStats {
            steps: 1200,
            collisions: 3,
            off_road_steps: 7,
            style_dev_ppm: None,
            boots: 2,
            refused_uploads: 1,
            security_counter: 5,
            flash_erases: 113,
            max_sector_erases: 2,
            replan: ReplanStats::default(),
        };
        let drive = stats.group("drive").unwrap();
        let names: heapless::Vec<&str, 8> = drive.fields.iter().map(|f| f.0).collect();
        assert_eq!(names, ["steps", "collisions", "off_road_steps"]);
        let fw = stats.group(FIRMWARE).unwrap();
        assert_eq!(fw.fields[3], ("flash_erases", 113));
        assert_eq!(fw.fields[4], ("max_sector_erases", 2));
        assert!(stats.group("smp_svr_stats").is_none());
        // Re-planning: the counts always, the estimate only while the image re-plans,
        // arrivals of the three lanes first.
        let idle = stats.group(REPLAN).unwrap();
        let names: heapless::Vec<&str, 12> = idle.fields.iter().map(|f| f.0).collect();
        assert_eq!(
            names,
            ["replans", "plans_started", "last_sweeps", "planning"]
        );
        let replanning = VehicleStats {
            replan: ReplanStats {
                replans: 2,
                plans_started: 3,
                last_sweeps: 229,
                planning: true,
                estimate_ppm: Some([[1, 2], [3, 4], [5, 6]]),
            },
            ..stats
        };
        let g = replanning.group(REPLAN).unwrap();
        assert_eq!(g.fields.len(), 10);
        assert_eq!(g.fields[2], ("last_sweeps", 229));
        assert_eq!(g.fields[3], ("planning", 1));
        assert_eq!(g.fields[6], ("p3_ppm", 5));
        assert_eq!(g.fields[7], ("v1_ppm", 2));
        assert_eq!(g.fields[9], ("v3_ppm", 6));
        for (r, id) in [
            (
                Response::StatList(GroupNames::from_slice(&GROUPS).unwrap()),
                id::LIST_OF_GROUPS,
            ),
            (Response::Stats(fw), id::GROUP_DATA),
            (Response::Stats(g), id::GROUP_DATA),
        ] {
            let n = r.encode(&Header { id, ..h }, &mut buf).unwrap();
            let (back_h, back) = Response::decode(&buf[..n]).unwrap();
            assert_eq!(back, r);
            assert_eq!((back_h.group, back_h.op), (group::STATISTICS, Op::ReadRsp));
        }
    }
}
