//! TRUSTED: `hjrl-verify`, the certificate checker (see proofs-notes/README.md): the
//! arguments (`cli::Args`) and the exit code of `cli::run`, with no untrusted extras.

#![forbid(unsafe_code)]

use clap::Parser;
use hjrl_check::cli;

fn main() -> std::process::ExitCode {
    cli::run(&cli::Args::parse(), &cli::Extras::default())
}
