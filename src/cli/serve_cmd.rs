//! `serve`: the output folder's page over HTTP on loopback, until Ctrl-C.

use std::io::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::Result;

use super::ServeArgs;

pub(super) fn serve(a: ServeArgs) -> Result<()> {
    let server = pantoscope::serve::Server::bind(&a.dir, a.port, !super::progress::quiet())?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    // The first handler of the process (serve writes no output set, whose handler exits).
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .map_err(|e| anyhow::anyhow!("cannot install the Ctrl-C handler: {e}"))?;
    let cells = match pantoscope::serve::cell::panels(&a.dir) {
        Ok(p) => format!("cells of {} panel(s) answered at /api/cell", p.len()),
        Err(e) => format!("no cells to run ({e})"),
    };
    println!("serving {} at {} ({cells}); Ctrl-C stops", a.dir.display(), server.url());
    let _ = std::io::stdout().flush();
    server.run(&stop);
    eprintln!("serve: stopped after {} requests", server.answered());
    Ok(())
}
