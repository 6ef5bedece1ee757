//! Binary morphology on 0/255 masks with square structuring elements ((2r+1)×(2r+1), as OpenCV's `MORPH_RECT`),
//! separable into a row and a column pass with running counts: O(pixels) whatever the radius. Pixels outside the
//! image count as background for dilation and as foreground for erosion (OpenCV's default border), so neither
//! operation invents or eats tool pixels at the image border.

/// Reusable scratch buffers.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    tmp: Vec<u8>,
    labels: Vec<u32>,
    parent: Vec<u32>,
    area: Vec<u32>,
}

/// The geometry of one pass: `lines` lines of `len` samples, line `l` starting at `l·stride`, samples `step` apart.
#[derive(Clone, Copy)]
struct Lines {
    len: usize,
    lines: usize,
    stride: usize,
    step: usize,
}

fn pass(src: &[u8], dst: &mut [u8], g: Lines, r: usize, dilate: bool) {
    // For each line (row or column), a window of 2r+1 samples; `outside` is how a sample beyond the edge counts.
    let outside = u32::from(!dilate);
    let full = 2 * r as u32 + 1;
    let len = g.len;
    for line in 0..g.lines {
        let base = line * g.stride;
        let at = |i: usize| u32::from(src[base + i * g.step] != 0);
        let mut count: u32 = outside * r as u32
            + (0..=r.min(len - 1)).map(at).sum::<u32>()
            + outside * r.saturating_sub(len - 1) as u32;
        for i in 0..len {
            let v = if dilate { count > 0 } else { count == full };
            dst[base + i * g.step] = if v { 255 } else { 0 };
            // Slide: drop i − r, add i + r + 1.
            let leaving = if i >= r { at(i - r) } else { outside };
            let entering = if i + r + 1 < len {
                at(i + r + 1)
            } else {
                outside
            };
            count = count + entering - leaving;
        }
    }
}

fn square(mask: &mut [u8], w: usize, h: usize, r: usize, dilate: bool, s: &mut Scratch) {
    if r == 0 || w == 0 || h == 0 {
        return;
    }
    s.tmp.resize(mask.len(), 0);
    let rows = Lines {
        len: w,
        lines: h,
        stride: w,
        step: 1,
    };
    let cols = Lines {
        len: h,
        lines: w,
        stride: 1,
        step: w,
    };
    pass(mask, &mut s.tmp, rows, r, dilate);
    pass(&s.tmp, mask, cols, r, dilate);
}

/// Dilation with a (2r+1)² square.
pub fn dilate(mask: &mut [u8], w: usize, h: usize, r: usize, s: &mut Scratch) {
    square(mask, w, h, r, true, s);
}

/// Erosion with a (2r+1)² square.
pub fn erode(mask: &mut [u8], w: usize, h: usize, r: usize, s: &mut Scratch) {
    square(mask, w, h, r, false, s);
}

/// Opening (erode, then dilate): removes specks narrower than 2r+1.
pub fn open(mask: &mut [u8], w: usize, h: usize, r: usize, s: &mut Scratch) {
    erode(mask, w, h, r, s);
    dilate(mask, w, h, r, s);
}

/// Closing (dilate, then erode): fills holes narrower than 2r+1.
pub fn close(mask: &mut [u8], w: usize, h: usize, r: usize, s: &mut Scratch) {
    dilate(mask, w, h, r, s);
    erode(mask, w, h, r, s);
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let p = parent[x as usize];
        parent[x as usize] = parent[p as usize];
        x = p;
    }
    x
}

/// Removes 8-connected foreground components with fewer than `min_area` pixels (two-pass labelling with
/// union–find).
pub fn remove_small_components(
    mask: &mut [u8],
    w: usize,
    h: usize,
    min_area: usize,
    s: &mut Scratch,
) {
    if min_area <= 1 || w == 0 || h == 0 {
        return;
    }
    s.labels.clear();
    s.labels.resize(mask.len(), 0);
    s.parent.clear();
    s.parent.push(0);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if mask[i] == 0 {
                continue;
            }
            // Already-visited 8-neighbours: W, NW, N, NE.
            let mut best = 0u32;
            let mut neighbours = [0u32; 4];
            if x > 0 {
                neighbours[0] = s.labels[i - 1];
            }
            if y > 0 {
                let up = i - w;
                if x > 0 {
                    neighbours[1] = s.labels[up - 1];
                }
                neighbours[2] = s.labels[up];
                if x + 1 < w {
                    neighbours[3] = s.labels[up + 1];
                }
            }
            for &n in &neighbours {
                if n != 0 {
                    let root = find(&mut s.parent, n);
                    if best == 0 {
                        best = root;
                    } else if root != best {
                        let (lo, hi) = if root < best {
                            (root, best)
                        } else {
                            (best, root)
                        };
                        s.parent[hi as usize] = lo;
                        best = lo;
                    }
                }
            }
            if best == 0 {
                best = s.parent.len() as u32;
                s.parent.push(best);
            }
            s.labels[i] = best;
        }
    }
    s.area.clear();
    s.area.resize(s.parent.len(), 0);
    for i in 0..mask.len() {
        let l = s.labels[i];
        if l != 0 {
            let root = find(&mut s.parent, l);
            s.labels[i] = root;
            s.area[root as usize] += 1;
        }
    }
    for (m, &l) in mask.iter_mut().zip(&s.labels) {
        if l != 0 && (s.area[l as usize] as usize) < min_area {
            *m = 0;
        }
    }
}
