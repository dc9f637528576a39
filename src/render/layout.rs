//! Where a figure's parts ended up, and the rules a readable figure keeps.
//!
//! Every renderer records its layout while it draws: the title box, each text it placed
//! (panel captions, legend entries, region and peak labels), each legend box, each plot area,
//! and an occupancy grid of the data marks it drew (line vertices and segments, markers,
//! boundary curves, measured points). Placement uses that record (a legend goes where no mark
//! is, a label moves off a curve), and the record is written into the PNG as an iTXt chunk
//! (`pantoscope-layout`, JSON), so a test can check any figure any command wrote
//! ([`read_layout`], [`Layout::violations`]) without a copy of the drawing code.

use serde::{Deserialize, Serialize};

/// Side of one cell of the mark grid, in pixels: placement and the checks use the same grid.
pub const MARK_CELL_PX: i32 = 6;

/// iTXt keyword of the layout record in every PNG the project writes.
pub const LAYOUT_KEY: &str = "pantoscope-layout";

/// A pixel rectangle, `x0 <= x < x1`, `y0 <= y < y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rect {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl Rect {
    pub fn new(x0: i32, y0: i32, x1: i32, y1: i32) -> Rect {
        Rect { x0, y0, x1, y1 }
    }
    /// The box of size `(w, h)` with its top-left corner at `(x, y)`.
    pub fn at(x: i32, y: i32, w: u32, h: u32) -> Rect {
        Rect { x0: x, y0: y, x1: x + w as i32, y1: y + h as i32 }
    }
    pub fn intersects(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
    pub fn inside(&self, o: &Rect) -> bool {
        self.x0 >= o.x0 && self.y0 >= o.y0 && self.x1 <= o.x1 && self.y1 <= o.y1
    }
    pub fn width(&self) -> i32 {
        self.x1 - self.x0
    }
    pub fn height(&self) -> i32 {
        self.y1 - self.y0
    }
}

/// What a placed text is; the overlap rules differ by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TextRole {
    Title,
    Caption,
    Legend,
    /// A label placed among the data (a peak, a region name): must not cover a mark.
    Label,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlacedText {
    pub role: TextRole,
    pub text: String,
    pub rect: Rect,
}

/// Occupancy of data marks on a grid of [`MARK_CELL_PX`] cells.
/// Where a plot's data lie in pixels: what a check needs to read a label's or a mark's data
/// coordinates back off the picture (its sign of mu, say) without the renderer's word for it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Extent {
    /// The plot's pixel box.
    pub rect: Rect,
    /// Data at the left and right edges (log10 of the value on a log axis).
    pub x: (f64, f64),
    /// Data at the bottom and top edges (log10 of the value on a log axis).
    pub y: (f64, f64),
    pub x_log: bool,
    pub y_log: bool,
}

impl Extent {
    /// The data y at pixel row `py`.
    pub fn y_at(&self, py: i32) -> f64 {
        let u = (self.rect.y1 - py) as f64 / self.rect.height().max(1) as f64;
        let v = self.y.0 + u * (self.y.1 - self.y.0);
        if self.y_log {
            10f64.powf(v)
        } else {
            v
        }
    }

    /// The data x at pixel column `px`.
    pub fn x_at(&self, px: i32) -> f64 {
        let u = (px - self.rect.x0) as f64 / self.rect.width().max(1) as f64;
        let v = self.x.0 + u * (self.x.1 - self.x.0);
        if self.x_log {
            10f64.powf(v)
        } else {
            v
        }
    }
}

/// What one drawn data element of a line panel is, for checks read off the pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DrawnKind {
    /// A line series.
    Line,
    /// A filled band between two curves (an uncertainty band).
    Band,
    /// A bar filled solid.
    SolidBar,
    /// A bar filled with diagonal hatching on white.
    HatchedBar,
    /// An indicator strip beside the plot (filled where its condition holds).
    Strip,
}

/// One data element a line panel drew, in the colour it drew it: what a check needs to find
/// it among the pixels (is a series visible anywhere, does it run on the frame, is a bar filled).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Drawn {
    /// Index into [`Layout::plots`] of the plot it belongs to.
    pub plot: usize,
    pub kind: DrawnKind,
    pub label: Option<String>,
    /// sRGB colour as drawn (no blending).
    pub color: [u8; 3],
    /// Its box, for bars and strips.
    pub rect: Option<Rect>,
    /// For a strip, the fraction of its length where the condition holds (what its fill must show).
    #[serde(default)]
    pub fraction: Option<f64>,
    /// For a line, its drawn length in pixels (inside the plot) and stroke width: how many
    /// pixels it would cover alone.
    #[serde(default)]
    pub length_px: f64,
    #[serde(default)]
    pub width_px: u32,
}

#[derive(Debug, Clone, PartialEq)]
pub struct MarkGrid {
    pub cols: i32,
    pub rows: i32,
    cells: Vec<bool>,
}

impl MarkGrid {
    pub fn new(width: u32, height: u32) -> MarkGrid {
        let cols = (width as i32 + MARK_CELL_PX - 1) / MARK_CELL_PX;
        let rows = (height as i32 + MARK_CELL_PX - 1) / MARK_CELL_PX;
        MarkGrid { cols, rows, cells: vec![false; (cols * rows) as usize] }
    }
    /// Mark the pixel `(x, y)`; pixels off the image are ignored.
    pub fn mark(&mut self, x: i32, y: i32) {
        if x < 0 || y < 0 {
            return;
        }
        let (c, r) = (x / MARK_CELL_PX, y / MARK_CELL_PX);
        if c < self.cols && r < self.rows {
            self.cells[(r * self.cols + c) as usize] = true;
        }
    }
    /// Mark a straight segment between two pixels, clipped to `clip`.
    pub fn segment(&mut self, a: (i32, i32), b: (i32, i32), clip: &Rect) {
        let (dx, dy) = ((b.0 - a.0) as f64, (b.1 - a.1) as f64);
        let n = (dx.abs().max(dy.abs()) / (MARK_CELL_PX as f64 / 2.0)).ceil().clamp(1.0, 100_000.0) as i32;
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = ((a.0 as f64 + dx * t).round() as i32, (a.1 as f64 + dy * t).round() as i32);
            if x >= clip.x0 && x < clip.x1 && y >= clip.y0 && y < clip.y1 {
                self.mark(x, y);
            }
        }
    }
    /// Mark every pixel of a rectangle.
    pub fn fill(&mut self, r: &Rect) {
        let mut y = r.y0;
        while y < r.y1 + MARK_CELL_PX {
            let mut x = r.x0;
            while x < r.x1 + MARK_CELL_PX {
                self.mark(x.min(r.x1 - 1), y.min(r.y1 - 1));
                x += MARK_CELL_PX;
            }
            y += MARK_CELL_PX;
        }
    }
    /// Whether any marked cell touches the rectangle.
    pub fn hits(&self, r: &Rect) -> bool {
        let c0 = (r.x0.max(0)) / MARK_CELL_PX;
        let r0 = (r.y0.max(0)) / MARK_CELL_PX;
        let c1 = ((r.x1 - 1).max(0) / MARK_CELL_PX).min(self.cols - 1);
        let r1 = ((r.y1 - 1).max(0) / MARK_CELL_PX).min(self.rows - 1);
        (r0..=r1).any(|row| (c0..=c1).any(|c| self.cells[(row * self.cols + c) as usize]))
    }
    /// Run lengths, alternating empty and marked, starting with empty.
    fn runs(&self) -> Vec<u32> {
        let mut out = Vec::new();
        let (mut cur, mut n) = (false, 0u32);
        for &c in &self.cells {
            if c == cur {
                n += 1;
            } else {
                out.push(n);
                cur = c;
                n = 1;
            }
        }
        out.push(n);
        out
    }
    fn from_runs(cols: i32, rows: i32, runs: &[u32]) -> Option<MarkGrid> {
        let mut cells = Vec::with_capacity((cols * rows) as usize);
        let mut cur = false;
        for &n in runs {
            cells.extend(std::iter::repeat_n(cur, n as usize));
            cur = !cur;
        }
        (cells.len() == (cols * rows) as usize).then_some(MarkGrid { cols, rows, cells })
    }
}

/// The layout record of one figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub width: u32,
    pub height: u32,
    pub texts: Vec<PlacedText>,
    pub legends: Vec<Rect>,
    pub plots: Vec<Rect>,
    /// Axis descriptions as drawn (each must name its unit in brackets).
    pub axis_labels: Vec<String>,
    pub marks: MarkGrid,
    /// Data extents of the plots (heatmaps and line panels).
    pub extents: Vec<Extent>,
    /// The data elements line panels drew, with their colours.
    pub drawn: Vec<Drawn>,
}

#[derive(Serialize, Deserialize)]
struct LayoutJson {
    width: u32,
    height: u32,
    texts: Vec<PlacedText>,
    legends: Vec<Rect>,
    plots: Vec<Rect>,
    axis_labels: Vec<String>,
    mark_cell_px: i32,
    mark_cols: i32,
    mark_rows: i32,
    mark_runs: Vec<u32>,
    #[serde(default)]
    extents: Vec<Extent>,
    #[serde(default)]
    drawn: Vec<Drawn>,
}

impl Layout {
    pub fn new(width: u32, height: u32) -> Layout {
        Layout {
            width,
            height,
            texts: Vec::new(),
            legends: Vec::new(),
            plots: Vec::new(),
            axis_labels: Vec::new(),
            marks: MarkGrid::new(width, height),
            extents: Vec::new(),
            drawn: Vec::new(),
        }
    }

    pub fn image(&self) -> Rect {
        Rect::new(0, 0, self.width as i32, self.height as i32)
    }

    pub fn text(&mut self, role: TextRole, text: &str, rect: Rect) {
        self.texts.push(PlacedText { role, text: text.to_string(), rect });
    }

    /// Whether a box is free for a label: inside `within`, over no mark, over no placed text.
    pub fn free(&self, r: &Rect, within: &Rect) -> bool {
        r.inside(within) && !self.marks.hits(r) && !self.texts.iter().any(|t| t.rect.intersects(r))
    }

    /// The layout rules a figure must keep, as a list of the ones it breaks (empty: all kept):
    /// a title, every axis label with its unit, every text and legend inside the image, no two
    /// titles, captions, legend entries or labels overlapping, no legend box or data label over
    /// a data mark.
    pub fn violations(&self) -> Vec<String> {
        let img = self.image();
        let mut v = Vec::new();
        for t in &self.texts {
            if !t.rect.inside(&img) {
                v.push(format!(
                    "{:?} text {:?} at {:?} is not inside the {}x{} image",
                    t.role, t.text, t.rect, self.width, self.height
                ));
            }
            if t.role == TextRole::Label && self.marks.hits(&t.rect) {
                v.push(format!("label {:?} at {:?} covers a data mark", t.text, t.rect));
            }
        }
        for (i, a) in self.texts.iter().enumerate() {
            for b in &self.texts[i + 1..] {
                if a.rect.intersects(&b.rect) {
                    v.push(format!(
                        "{:?} text {:?} at {:?} overlaps {:?} text {:?} at {:?}",
                        a.role, a.text, a.rect, b.role, b.text, b.rect
                    ));
                }
            }
        }
        for l in &self.legends {
            if !l.inside(&img) {
                v.push(format!("legend at {l:?} is not inside the image"));
            }
            if self.marks.hits(l) {
                v.push(format!("legend at {l:?} covers a data mark"));
            }
        }
        for a in &self.axis_labels {
            let unit = a.find('[').is_some_and(|i| a[i..].contains(']'));
            if !a.is_empty() && !unit {
                v.push(format!("axis label {a:?} names no unit ([-] when dimensionless)"));
            }
        }
        if !self.texts.iter().any(|t| t.role == TextRole::Title) {
            v.push("the figure has no title".into());
        }
        v
    }

    fn to_json(&self) -> String {
        let j = LayoutJson {
            width: self.width,
            height: self.height,
            texts: self.texts.clone(),
            legends: self.legends.clone(),
            plots: self.plots.clone(),
            axis_labels: self.axis_labels.clone(),
            mark_cell_px: MARK_CELL_PX,
            mark_cols: self.marks.cols,
            mark_rows: self.marks.rows,
            mark_runs: self.marks.runs(),
            extents: self.extents.clone(),
            drawn: self.drawn.clone(),
        };
        serde_json::to_string(&j).expect("a layout always serialises")
    }
}

/// The layout record of a PNG written by this project (`None`: the file has none or is not a PNG).
pub fn read_layout(png: &[u8]) -> Option<Layout> {
    let dec = png::Decoder::new(std::io::Cursor::new(png));
    let reader = dec.read_info().ok()?;
    let info = reader.info();
    let chunk = info.utf8_text.iter().find(|c| c.keyword == LAYOUT_KEY)?;
    let text = chunk.get_text().ok()?;
    let j: LayoutJson = serde_json::from_str(&text).ok()?;
    if j.mark_cell_px != MARK_CELL_PX {
        return None;
    }
    Some(Layout {
        width: j.width,
        height: j.height,
        texts: j.texts,
        legends: j.legends,
        plots: j.plots,
        axis_labels: j.axis_labels,
        marks: MarkGrid::from_runs(j.mark_cols, j.mark_rows, &j.mark_runs)?,
        extents: j.extents,
        drawn: j.drawn,
    })
}

/// Encode an RGB buffer as PNG with the layout record embedded.
pub(crate) fn encode_png_with_layout(buf: &[u8], w: u32, h: u32, layout: &Layout) -> anyhow::Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        // Figures are written once and read often: the smaller file is worth the milliseconds.
        enc.set_compression(png::Compression::Best);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        enc.add_itxt_chunk(LAYOUT_KEY.to_string(), layout.to_json())?;
        let mut writer = enc.write_header()?;
        writer.write_image_data(buf)?;
    }
    Ok(out)
}

/// Longest label laid out, characters: two lines at the smallest size on the widest figure
/// hold fewer; a longer one (a 100,000-character model name) is shortened in the middle first,
/// so that layout costs the same for any input.
pub(crate) const MAX_LABEL_CHARS: usize = 600;

/// `text` shortened in the middle to `keep` characters with an ellipsis (whole if it is that short).
fn middle_ellipsis(chars: &[char], keep: usize) -> String {
    if chars.len() <= keep {
        return chars.iter().collect();
    }
    let head: String = chars[..keep / 2].iter().collect();
    let tail: String = chars[chars.len() - (keep - keep / 2)..].iter().collect();
    format!("{head}…{tail}")
}

/// Text fitted to a width: the largest font size in `sizes` at which it fits on one line, else
/// two lines at the smallest size broken at a space, else one line shortened in the middle with
/// an ellipsis. Returns the lines, the size and each line's pixel size.
pub(crate) fn fit_text(text: &str, max_w: u32, sizes: (u32, u32)) -> (Vec<String>, u32, Vec<(u32, u32)>) {
    let measure = |s: &str, size: u32| super::text_size(s, size);
    let chars: Vec<char> = text.chars().collect();
    let bounded = middle_ellipsis(&chars, MAX_LABEL_CHARS);
    let text = bounded.as_str();
    for size in (sizes.1..=sizes.0).rev() {
        let m = measure(text, size);
        if m.0 <= max_w {
            return (vec![text.to_string()], size, vec![m]);
        }
    }
    let size = sizes.1;
    let words: Vec<&str> = text.split(' ').collect();
    // The break that balances the two lines best among those where both fit.
    let mut best: Option<(u32, usize)> = None;
    for k in 1..words.len() {
        let (a, b) = (words[..k].join(" "), words[k..].join(" "));
        let (wa, wb) = (measure(&a, size).0, measure(&b, size).0);
        if wa <= max_w && wb <= max_w {
            let worst = wa.max(wb);
            if best.is_none_or(|(w, _)| worst < w) {
                best = Some((worst, k));
            }
        }
    }
    if let Some((_, k)) = best {
        let lines = vec![words[..k].join(" "), words[k..].join(" ")];
        let sz = lines.iter().map(|l| measure(l, size)).collect();
        return (lines, size, sz);
    }
    // The longest middle-shortened form that fits, by bisection on the characters kept (the
    // width grows with them): a handful of measurements, not one per character.
    let chars: Vec<char> = text.chars().collect();
    let (mut lo, mut hi) = (0usize, chars.len());
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if measure(&middle_ellipsis(&chars, mid), size).0 <= max_w {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let s = if lo >= 4 { middle_ellipsis(&chars, lo) } else { "…".to_string() };
    let m = measure(&s, size);
    (vec![s], size, vec![m])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mark_grid_round_trips_and_hits() {
        let mut g = MarkGrid::new(100, 50);
        g.segment((0, 0), (99, 49), &Rect::new(0, 0, 100, 50));
        let back = MarkGrid::from_runs(g.cols, g.rows, &g.runs()).unwrap();
        assert_eq!(back, g);
        assert!(g.hits(&Rect::new(45, 20, 55, 30)));
        assert!(!g.hits(&Rect::new(0, 30, 20, 50)));
    }

    #[test]
    fn long_text_is_fitted() {
        let long = "diagnose: /a/very/long/path/that/does/not/fit/anywhere/in/a/small/figure/data.toml vs model";
        let (lines, _, sizes) = fit_text(long, 300, (20, 12));
        assert!(sizes.iter().all(|s| s.0 <= 300), "{lines:?} {sizes:?}");
        let (lines, size, _) = fit_text("short", 300, (20, 12));
        assert_eq!((lines.len(), size), (1, 20));
    }
}
