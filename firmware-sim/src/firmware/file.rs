//! The SMP file group (group 8, defined in [`hwirl_core::wire::smp::file`]) on the
//! firmware: the recorded drive ([`crate::recorder`]) as the one, read-only file
//! [`DRIVE_FILE`]. A download of another name is answered `FS_MGMT_ERR_FILE_NOT_FOUND`,
//! every upload `FS_MGMT_ERR_READ_ONLY_FILESYSTEM` (the vehicle has no writable file
//! system), as Zephyr's `fs_mgmt` answers them.

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::highway::{Action, State};
use hwirl_core::wire::smp::file::{self, NAME_LEN, fs_err};
use hwirl_core::wire::smp::{Request, Response};

use super::Firmware;
use crate::recorder::{DRIVE_FILE, DriveRecord};
use crate::update::ClientId;

impl<F: NorFlash> Firmware<F> {
    /// Record one control step of the drive (the state and the action taken), for the
    /// file [`DRIVE_FILE`].
    pub fn record_step(&mut self, state: State, action: Action) {
        self.record.record(state, action);
    }

    /// The recorded drive.
    pub const fn drive_record(&self) -> &DriveRecord {
        &self.record
    }

    /// The answer to a file group request; a download's data is cut into `chunk`.
    pub(super) fn file_answer<'r>(
        &mut self,
        request: &Request<'r>,
        client: ClientId,
        chunk: &'r mut [u8],
    ) -> Response<'r> {
        let name = match request {
            Request::FileDownload { name, .. } | Request::FileStatus { name } => *name,
            _ => return file::error(fs_err::READ_ONLY_FILESYSTEM),
        };
        if name.is_empty() || name.len() > NAME_LEN {
            return file::error(fs_err::FILE_INVALID_NAME);
        }
        if name != DRIVE_FILE {
            return file::error(fs_err::FILE_NOT_FOUND);
        }
        match *request {
            Request::FileDownload { off, .. } => match self.record.download(client, off, chunk) {
                Ok(c) => Response::FileChunk {
                    off,
                    data: chunk.get(..c.n).unwrap_or(&[]),
                    len: (off == 0).then_some(c.len),
                },
                Err(e) => file::error(e),
            },
            _ => Response::FileLen {
                len: self.record.file_len() as u64,
            },
        }
    }
}
