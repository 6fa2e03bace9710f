//! Files in and out: atomic outputs, the typed error for bad input files, and the generic
//! MDP folder format that other tools exchange MDPs through.
//!
//! | module | what it holds |
//! | --- | --- |
//! | [`budget`] | the resource budget of every reader: the largest file, state count, features, episodes |
//! | [`files`] | atomic writes (temporary file, sync, rename), [`files::InputError`], the CSV reader with line positions |
//! | [`output_set`] | the files of one run written as one (a temporary folder beside the target, moved in, the report last); no output over an input or a secret key |
//! | [`mdp_folder`] | the MDP folder format (`transitions.csv`, `start.csv`, `features.csv`, demonstrations), read and written |

pub(crate) mod budget;
pub(crate) mod files;
pub(crate) mod mdp_folder;
pub(crate) mod output_set;
