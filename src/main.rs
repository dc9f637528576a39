//! The `pantoscope` binary: parse the command line, run it, print the error chain on failure.

mod cli;

use clap::Parser;

fn main() {
    let cli = cli::Cli::parse();
    if let Err(err) = cli::run(cli) {
        eprintln!("error: {err}");
        for cause in err.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(pantoscope::error::exit_code(&err));
    }
}
