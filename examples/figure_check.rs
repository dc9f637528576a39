//! Check the layout record of every PNG under the given folders (default `out/`) against the
//! figure rules (`render::Layout::violations`):
//! `cargo run --release --example figure_check -- out/`.

use std::path::{Path, PathBuf};

fn pngs(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            pngs(&p, out);
        } else if p.extension().is_some_and(|e| e == "png") {
            out.push(p);
        }
    }
}

fn main() {
    let mut files = Vec::new();
    let mut dirs: Vec<String> = std::env::args().skip(1).collect();
    if dirs.is_empty() {
        dirs.push("out".into());
    }
    for a in &dirs {
        pngs(Path::new(a), &mut files);
    }
    let mut bad = 0;
    for f in &files {
        let bytes = std::fs::read(f).expect("readable PNG");
        match pantoscope::render::read_layout(&bytes) {
            None => {
                bad += 1;
                println!("{}: no layout record", f.display());
            }
            Some(l) => {
                let v = l.violations();
                if !v.is_empty() {
                    bad += 1;
                }
                for x in v {
                    println!("{}: {x}", f.display());
                }
            }
        }
    }
    println!("{} figures under {}, {} with violations", files.len(), dirs.join(", "), bad);
    std::process::exit(i32::from(bad > 0));
}
