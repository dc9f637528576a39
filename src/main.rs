//! The `pantoscope` binary: parse the command line, run it, print the error chain on failure.

use clap::Parser;

fn main() {
    let cli = pantoscope::cli::Cli::parse();
    if let Err(err) = pantoscope::cli::run(cli) {
        eprintln!("error: {err}");
        for cause in err.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(pantoscope::cli::exit_code(&err));
    }
}
