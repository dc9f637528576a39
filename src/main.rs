//! The `pantoscope` binary: parse the command line, run it, print the error chain on failure.

mod cli;

use clap::Parser;

fn main() {
    quiet_headless_vulkan();
    let cli = cli::Cli::parse();
    if !matches!(cli.command, cli::Command::Serve(_)) {
        stop_on_a_closed_pipe();
    }
    if let Err(err) = cli::run(cli) {
        // Every message through one filter: no 300-digit numbers, wherever they were formatted.
        eprintln!("error: {}", pantoscope::io::tame_numbers(&err.to_string()));
        for cause in err.chain().skip(1) {
            eprintln!("  caused by: {}", pantoscope::io::tame_numbers(&cause.to_string()));
        }
        std::process::exit(pantoscope::error::exit_code(&err));
    }
}

/// `pantoscope ... | head -1`: Rust ignores SIGPIPE, so the first print after the reader has gone
/// panics ("failed printing to stdout: Broken pipe") with a backtrace. A command ends there the
/// Unix way instead, by the signal's default action; its output set is committed before it
/// prints. Not for `serve`: a browser closing a connection must not stop the server.
fn stop_on_a_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: called before any other thread exists; SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Mesa's implicit Vulkan layer `VK_LAYER_MESA_device_select` connects to a Wayland display while
/// adapters are enumerated, and libwayland prints "error: XDG_RUNTIME_DIR is invalid or not set"
/// on every headless machine (twice per backend probe) though nothing is wrong. With no display
/// there is no default device for the layer to pick, so it is switched off (`NODEVICE_SELECT`,
/// Mesa's own switch; pantoscope ranks adapters itself). Set here, before any thread exists.
fn quiet_headless_vulkan() {
    let headless = std::env::var_os("WAYLAND_DISPLAY").is_none() && std::env::var_os("DISPLAY").is_none();
    if headless && std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}
