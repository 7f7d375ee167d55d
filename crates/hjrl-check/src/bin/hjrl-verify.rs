//! TRUSTED: `hjrl-verify`, the certificate checker (see proofs-notes/README.md): the
//! arguments (`cli::Args`) and the exit code of `cli::run`, with no untrusted extras.

#![forbid(unsafe_code)]

use hjrl_check::cli;

fn main() -> std::process::ExitCode {
    cli::main_with(&cli::Extras::default())
}
