//! The resource budget of every reader: the largest input each one accepts, checked before
//! anything of that size is allocated.
//!
//! A breach is refused with an [`InputError`](crate::io::files::InputError) naming the
//! file (and the line, where one line is to blame) and the limit, so that no input can make
//! a command allocate gigabytes or run for hours. The limits are far above what the
//! paper's experiment and the generic solvers need (the highway is 5,000 states and 25,000
//! pairs; `bench-scale` goes to 1,048,576 states), and small enough that the largest
//! accepted input of each kind fits in 1 GiB of memory beside the program.
//!
//! | what | limit | where it is checked |
//! | --- | --- | --- |
//! | a CSV file (MDP folder files, demonstrations, policies, rewards, recordings) | [`MAX_CSV_BYTES`] | its size, before it is read |
//! | a small text file (keys) | [`MAX_TEXT_BYTES`] | its size, before it is read |
//! | an image file | [`hwirl_core::image::MAX_IMAGE_LEN`] | its size, before it is read |
//! | states, actions and state-action pairs of an MDP | [`MAX_STATES`]; actions also [`crate::MAX_ACTIONS`] (256: an action is a byte) | each index as it is parsed, the pairs before the tables |
//! | state-action pairs x features | [`MAX_PAIR_FEATURES`] | `features.csv`'s header, before the feature matrix |
//! | episodes of a demonstrations file | [`MAX_EPISODES`] | each new episode |
//! | behaviour cloning's nearest-visited-state search (`irl --learner bc`) | [`crate::MAX_CLONE_DISTANCES`] distances (unvisited x visited states) | before the search |
//! | a drive, a recording or a firmware drive | [`hwirl_core::simulator::MAX_DRIVE_STEPS`] | the argument, and each recorded row |
//! | an MDP given as arrays (Python) | [`MAX_STATES`] pairs, [`crate::MAX_ACTIONS`] actions | [`crate::mdp::check_shape`], on the shape, before the arrays are copied |
//! | the seeds of a run (`seeds`, `--seeds`) | [`MAX_SEEDS`] | the configuration's validation ([`crate::config::validate`]) |
//! | `eval_steps` | [`hwirl_core::simulator::MAX_DRIVE_STEPS`] | the configuration's validation |
//! | `demo_steps`, and `demo_steps` x `demos_per_style`; `demos_per_style` | [`MAX_DEMO_STEPS`]; [`MAX_DEMOS_PER_STYLE`] | the configuration's validation |
//! | the runs of a sweep (cells x seeds) | [`MAX_SWEEP_RUNS`] | [`crate::sweep::SweepConfig::cells`], before any cell is built |
//!
//! Reading a CSV file of `n` bytes holds at most about `6 n` bytes while it is parsed (the
//! text, the trimmed fields, four bytes per field end and per line number) and about `3 n`
//! after, so the largest accepted one stays under 1 GiB.

/// Largest CSV file read, in bytes (128 MiB: a `transitions.csv` of about 5 million rows;
/// `bench-scale`'s 512 x 512 gridworld, 4,194,288 rows, is 102 MB).
pub const MAX_CSV_BYTES: u64 = 128 << 20;

/// Largest small text file read (a key file), in bytes.
pub const MAX_TEXT_BYTES: u64 = 64 << 10;

/// Largest number of states, of actions, and of state-action pairs accepted from a file
/// (keeps a typo such as `4000000000` from allocating gigabytes; the indices fit in `u32`).
pub const MAX_STATES: usize = 10_000_000;

/// Largest number of state-action pairs times features in `features.csv` (2^25: 256 MiB of
/// `f64`, e.g. 1,048,576 states x 4 actions x 8 features).
pub const MAX_PAIR_FEATURES: usize = 1 << 25;

/// Largest number of episodes in a demonstrations file.
pub const MAX_EPISODES: usize = 1_000_000;

/// Most seeds one run goes over (`seeds` in a configuration, `--seeds`): each seed is a
/// whole experiment.
pub const MAX_SEEDS: usize = 1000;

/// Most demonstrations per style (`demos_per_style`).
pub const MAX_DEMOS_PER_STYLE: u32 = 1000;

/// Most demonstration steps per style: `demo_steps`, and `demo_steps x demos_per_style`
/// (the 19 styles' drives are held at once, 8 bytes a step: 152 MB at this limit; the
/// paper's is 1200).
pub const MAX_DEMO_STEPS: u64 = 1_000_000;

/// Most runs of the experiment in one sweep: cells x seeds.
pub const MAX_SWEEP_RUNS: usize = 10_000;
