//! Files in and out: the readers' resource budget, bounded reads, atomic outputs and the
//! typed errors of bad input files and failed writes.
//!
//! Only the errors and the budgets are public: they are what a caller of the readers and
//! writers elsewhere in the crate (the MDP folder format of [`crate::folder`], the
//! configuration files, the reports) sees. How files are read and written (bounded reads,
//! a temporary file then a rename, one run's files moved in as one) is this module's own.
//!
//! | module | what it holds |
//! | --- | --- |
//! | `budget` | the resource budget of every reader: the largest file, state count, features, episodes |
//! | `files` | atomic writes (temporary file, sync, rename), [`InputError`], the CSV reader with line positions |
//! | `output_set` | the files of one run written as one (a temporary folder beside the target, moved in, the report last); no output over an input or a secret key |
//!
//! ```
//! use hwirl::folder::read_folder;
//! use hwirl::io::MAX_CSV_BYTES;
//!
//! // A reader refuses what is wrong with one line naming the file.
//! let dir = tempfile::tempdir().unwrap();
//! let error = read_folder(dir.path()).unwrap_err();
//! assert!(error.to_string().contains("transitions.csv"), "{error}");
//! assert!(MAX_CSV_BYTES > 0);
//! ```

pub(crate) mod budget;
pub(crate) mod files;
pub(crate) mod output_set;

pub use budget::{
    MAX_CSV_BYTES, MAX_DEMO_STEPS, MAX_DEMOS_PER_STYLE, MAX_EPISODES, MAX_PAIR_FEATURES, MAX_SEEDS,
    MAX_STATES, MAX_SWEEP_RUNS, MAX_TEXT_BYTES,
};
pub use files::InputError;
pub use output_set::WriteError;
