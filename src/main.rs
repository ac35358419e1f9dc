//! The `sgdor` binary: parses the command line ([`cli`], part of the binary, not of the
//! library) and runs the library; a failure is one line on stderr, `error: ...`, exit status 2.

mod cli;

use clap::Parser;

fn main() {
    let args = cli::Cli::try_parse().unwrap_or_else(|e| cli::usage_error(e));
    if let Err(e) = cli::run(args) {
        eprintln!("error: {}", cli::error_line(&e));
        std::process::exit(2);
    }
}
