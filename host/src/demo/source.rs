//! Where a driver comes from: a style, a learned policy table, a policy image or a
//! recorded drive.
//!
//! `hwirl watch` and `hwirl render` take their drivers as [`PolicySource`]s and turn them
//! into [`Driver`]s with [`PolicySource::load`], which reads and checks any file. A new kind
//! of source is one more variant here, one more arm in [`PolicySource::load`] that returns
//! [`Driver::Policy`], and one more flag in the CLI; nothing downstream changes. A policy
//! image (`--image FILE.hwi`) is read with [`read_image_policy`]: every check of the image
//! format, the signature too when a public key is given.
//!
//! ```
//! use hwirl::core::style::Style;
//! use hwirl::demo::{Driver, PolicySource};
//!
//! let driver = PolicySource::Style(Style::LM3).load().unwrap();
//! assert_eq!(driver.name(), "LM3");
//! assert!(matches!(driver, Driver::Policy { .. }));
//! ```

use std::fmt;
use std::path::{Path, PathBuf};

use hwirl_core::image::{PublicKey, ValidImage};
use hwirl_core::style::{Policy, Style};

use crate::demo::drive::{Step, read_trajectory_csv};
use crate::io::files::InputError;
use crate::policy::TabularPolicy;

/// A driver named on the command line, not yet loaded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PolicySource {
    /// One of the paper's 19 styles (`--style LM3`).
    Style(Style),
    /// A `state,action` policy table (`--policy FILE.csv`), e.g. a learned policy.
    Table(PathBuf),
    /// A policy image (`--image FILE.hwi`), checked without its signature (`hwirl drive
    /// --image --pubkey` checks that too, with [`read_image_policy`]).
    Image(PathBuf),
    /// A recorded drive, `t,lane,d1,d2,d3,action` (`--demo FILE.csv`), e.g. from
    /// `hwirl play --record`: it is replayed, and it brings its own traffic.
    Recording(PathBuf),
}

impl PolicySource {
    /// The name shown above the driver's pane: the style's short name or the file's name.
    pub fn name(&self) -> String {
        match self {
            PolicySource::Style(s) => s.name().to_owned(),
            PolicySource::Table(p) | PolicySource::Image(p) | PolicySource::Recording(p) => {
                file_name(p)
            }
        }
    }

    /// Read and check what the source names.
    ///
    /// # Errors
    /// An [`InputError`] naming the file and line when a file is missing or malformed, or
    /// when a recording's lanes do not follow its own actions.
    pub fn load(&self) -> Result<Driver, InputError> {
        let name = self.name();
        Ok(match self {
            PolicySource::Style(s) => Driver::Policy {
                name,
                policy: Box::new(*s),
            },
            PolicySource::Table(path) => Driver::Policy {
                name,
                policy: Box::new(TabularPolicy::read_csv(path)?),
            },
            PolicySource::Image(path) => Driver::Policy {
                name,
                policy: Box::new(read_image_policy(path, None)?.policy),
            },
            PolicySource::Recording(path) => {
                let steps = read_trajectory_csv(path)?;
                check_lanes_follow_actions(path, &steps)?;
                Driver::Recording { name, steps }
            }
        })
    }
}

impl fmt::Display for PolicySource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PolicySource::Style(s) => write!(f, "style {s}"),
            PolicySource::Table(p) => write!(f, "policy {}", p.display()),
            PolicySource::Image(p) => write!(f, "image {}", p.display()),
            PolicySource::Recording(p) => write!(f, "recording {}", p.display()),
        }
    }
}

/// A loaded driver: something that picks an action in every state, or a recorded drive
/// to replay.
pub enum Driver {
    /// A policy: one action for every state.
    Policy {
        /// The name shown above its pane.
        name: String,
        /// The policy.
        policy: Box<dyn Policy>,
    },
    /// A recorded drive, replayed action by action on its own traffic.
    Recording {
        /// The name shown above its pane.
        name: String,
        /// The recorded steps, `t = 0, 1, ...`, each lane following the previous action.
        steps: Vec<Step>,
    },
}

impl Driver {
    /// A policy driver named `name`.
    pub fn policy(name: &str, policy: impl Policy + 'static) -> Driver {
        Driver::Policy {
            name: name.to_owned(),
            policy: Box::new(policy),
        }
    }

    /// The name shown above the driver's pane.
    pub fn name(&self) -> &str {
        match self {
            Driver::Policy { name, .. } | Driver::Recording { name, .. } => name,
        }
    }
}

impl fmt::Debug for Driver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Driver::Policy { name, .. } => write!(f, "Driver::Policy({name})"),
            Driver::Recording { name, steps } => {
                write!(f, "Driver::Recording({name}, {} steps)", steps.len())
            }
        }
    }
}

/// The policy of an image file and what its header says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImagePolicy {
    /// The image's policy, one action per state.
    pub policy: TabularPolicy,
    /// The style name stored in the image.
    pub style: String,
    /// The image's sequence number.
    pub sequence: u64,
    /// Whether the signature was checked (a public key was given).
    pub signature_checked: bool,
}

/// Read an image file and check it: every check of the image format, and the Ed25519
/// signature when `key` is given.
///
/// # Errors
/// An [`InputError`] naming the file and the first failed check.
pub fn read_image_policy(path: &Path, key: Option<&PublicKey>) -> Result<ImagePolicy, InputError> {
    let bytes = crate::image::read_image_file(path)?;
    let checked = match key {
        Some(k) => ValidImage::validate(&bytes, k),
        None => ValidImage::validate_unauthenticated(&bytes).map(|u| *u.contents()),
    };
    let image = checked.map_err(|e| InputError::whole(path, format!("image check failed: {e}")))?;
    Ok(ImagePolicy {
        policy: TabularPolicy::from_policy(&image),
        style: image.style_name().to_owned(),
        sequence: image.sequence(),
        signature_checked: key.is_some(),
    })
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// A replay puts the ego where the recorded action sent it, so the recorded lanes must be
/// exactly those: a hand-edited file where they are not is refused rather than replayed
/// differently from what it says.
fn check_lanes_follow_actions(path: &Path, steps: &[Step]) -> Result<(), InputError> {
    for pair in steps.windows(2) {
        if let [prev, next] = pair
            && next.state.lane() != prev.action.target()
        {
            return Err(InputError::whole(
                path,
                format!(
                    "t = {}: lane {} does not follow action {} taken at t = {}",
                    next.t,
                    next.state.lane(),
                    prev.action,
                    prev.t
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::drive::{DriveConfig, drive, write_trajectory_csv};

    #[test]
    fn sources_load_styles_tables_and_recordings() {
        let dir = tempfile::tempdir().unwrap();
        let table = dir.path().join("lm3.csv");
        TabularPolicy::from_policy(&Style::LM3)
            .write_csv(&table)
            .unwrap();
        let rec = dir.path().join("me.csv");
        let run = drive(
            &Style::MN,
            &DriveConfig {
                steps: 20,
                ..DriveConfig::default()
            },
        );
        write_trajectory_csv(&rec, &run.trajectory).unwrap();

        let d = PolicySource::Table(table).load().unwrap();
        assert_eq!(d.name(), "lm3.csv");
        match PolicySource::Recording(rec).load().unwrap() {
            Driver::Recording { name, steps } => {
                assert_eq!(name, "me.csv");
                assert_eq!(steps, run.trajectory);
            }
            other => panic!("expected a recording, got {other:?}"),
        }
    }

    #[test]
    fn a_recording_whose_lanes_ignore_its_actions_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let rec = dir.path().join("bad.csv");
        std::fs::write(&rec, "t,lane,d1,d2,d3,action\n0,2,9,9,9,1\n1,3,9,9,9,3\n").unwrap();
        let err = PolicySource::Recording(rec.clone()).load().unwrap_err();
        assert_eq!(
            err.to_string(),
            format!(
                "{}: t = 1: lane 3 does not follow action 1 taken at t = 0",
                rec.display()
            )
        );
    }

    #[test]
    fn an_image_loads_as_its_policy_and_a_damaged_one_is_refused() {
        use hwirl_core::image::{EXAMPLE_SECRET_KEY, SigningKey, example_public_key};
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lm3.hwi");
        let policy = TabularPolicy::from_policy(&Style::LM3);
        let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
        let input = crate::image::export::ExportInput::policy_only(&policy, "LM3", 4);
        crate::image::export::export_image(&path, &input, &key).unwrap();
        let loaded = read_image_policy(&path, Some(&example_public_key())).unwrap();
        assert_eq!((loaded.style.as_str(), loaded.sequence), ("LM3", 4));
        assert_eq!(loaded.policy, policy);
        let d = PolicySource::Image(path.clone()).load().unwrap();
        assert_eq!(d.name(), "lm3.hwi");
        let other = SigningKey::from_bytes(&[1; 32]).verifying_key();
        let e = read_image_policy(&path, Some(&other))
            .unwrap_err()
            .to_string();
        assert!(
            e.ends_with(
                "image check failed: image is signed for another key (its key hash differs from this public key's)"
            ),
            "{e}"
        );
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[200] ^= 1;
        std::fs::write(&path, &bytes).unwrap();
        let e = read_image_policy(&path, None).unwrap_err().to_string();
        assert!(e.contains("SHA-256 mismatch"), "{e}");
    }

    #[test]
    fn a_missing_table_names_the_file() {
        let err = PolicySource::Table("/nonexistent/p.csv".into())
            .load()
            .unwrap_err();
        assert!(
            err.to_string()
                .starts_with("/nonexistent/p.csv: cannot read")
        );
    }
}
