//! orthotact's lower layers, one crate so that Cargo keeps them below the rest: the domain's
//! words (`clock`, `text`, `vocab`, `stats`, `jobs`, `signals`, `files`), `signal`,
//! `model_spec`, `protocol`, `config`, `session`, `subjects`, `device` and `sweep` (one command over a grid of its flags, locally or on Slurm). Nothing here links
//! libtorch, a physics engine or the terminal, which is why the command-line handlers of these
//! concepts (`commands`) run in the `orthotact` binary that starts in milliseconds.
//! `docs/architecture.md` gives the layers within.

pub mod clock;
pub mod commands;
pub mod config;
pub mod device;
pub mod files;
pub mod jobs;
pub mod model_spec;
pub mod protocol;
pub mod session;
pub mod signal;
pub mod signals;
pub mod stats;
pub mod subjects;
pub mod sweep;
pub mod text;
pub mod vocab;
pub mod worker;
