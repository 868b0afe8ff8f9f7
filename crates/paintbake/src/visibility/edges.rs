//! The depth pre-pass's coverage test: which pixel centres an outline covers, decided by
//! watertight edge functions ([`Edge`]), and the run of them on a row
//! ([`covered_run`]) found from where the edges cross it instead of by testing every
//! centre of the outline's bounding box.

use glam::Vec2;

/// One edge of an outline as a coverage test that two triangles sharing the edge agree
/// on to the bit, so that no pixel centre falls through the crack between them and none
/// is claimed by both (a watertight rasteriser).
///
/// The edge function is evaluated from the edge's endpoints in one canonical order
/// (by y, then x), whichever way the outline runs along it, so both triangles compute the
/// very same value and only its sign differs; an evaluation written per direction (or
/// expanded into the affine form α + β·x + γ·y) rounds differently for each, and pixel
/// centres lying on a shared edge, which a view looking along the demo vase's axis has
/// by the dozen, were left out by both. A centre exactly on the edge goes to the
/// triangle that lies on the canonical edge's positive side, a tie rule that depends on
/// the edge alone and so picks exactly one of the two.
#[derive(Clone, Copy)]
pub(super) struct Edge {
    from: Vec2,
    to: Vec2,
    /// +1 where the outline's inside is the canonical edge function's positive side.
    inside: f32,
}

impl Edge {
    /// The edge from `c0` to `c1` of an outline whose signed area has sign `winding`.
    pub(super) fn new(c0: Vec2, c1: Vec2, winding: f32) -> Self {
        let forward = (c0.y, c0.x) <= (c1.y, c1.x);
        let (from, to) = if forward { (c0, c1) } else { (c1, c0) };
        // Inside is where winding · (c1 − c0) × (q − c0) ≥ 0.
        let inside = if forward { winding } else { -winding };
        Edge { from, to, inside }
    }

    /// An edge that covers every pixel centre, to fill a triangle's outline up to four
    /// edges (its edge function is +0 at every centre, all of which lie at x, y > 0).
    pub(super) const EVERYWHERE: Edge = Edge {
        from: Vec2::ZERO,
        to: Vec2::ZERO,
        inside: 1.0,
    };

    /// The edge's test along the row of pixel centres at `y`: the edge function's term
    /// in y is the same for the whole row.
    #[inline]
    pub(super) fn along_row(&self, y: f32) -> RowEdge {
        RowEdge {
            at_row: (self.to.x - self.from.x) * (y - self.from.y),
            slope: self.to.y - self.from.y,
            from_x: self.from.x,
            positive: self.inside > 0.0,
        }
    }
}

/// An [`Edge`] on one row of pixel centres: the very products and difference of its
/// edge function, the row's term computed once.
#[derive(Clone, Copy)]
pub(super) struct RowEdge {
    at_row: f32,
    slope: f32,
    from_x: f32,
    positive: bool,
}

impl RowEdge {
    /// Whether the pixel centre at `x` on this row lies on the outline's side.
    #[inline]
    pub(super) fn covers(&self, x: f32) -> bool {
        let e = self.at_row - self.slope * (x - self.from_x);
        // On the edge (e = ±0) only the triangle on the positive side takes the centre.
        if self.positive { e >= 0.0 } else { e < 0.0 }
    }

    /// About where the edge crosses the row, in pixels (x, not x + 0.5): an estimate
    /// only, the test itself decides every centre.
    #[inline]
    fn crossing(&self) -> f32 {
        self.from_x + self.at_row / self.slope
    }

    /// Whether the centre of pixel `x` is on the outline's side.
    #[inline]
    fn covers_pixel(&self, x: i64) -> bool {
        self.covers(x as f32 + 0.5)
    }
}

/// The pixels `first..=last` of a row whose centres all four edges cover: exactly those
/// that testing each centre would take, or `None`.
///
/// Each step of [`RowEdge::covers`] (a difference, a product, a difference) rounds
/// monotonically, so along a row an edge's function never turns back: the centres an
/// edge covers are all those before some pixel, all those from some pixel on, or all or
/// none of them (a horizontal edge), and four such sets meet in one run. Each edge's end
/// of the run starts at its estimated crossing and is then moved by the test itself until
/// the pixel inside passes and the one outside fails, so the estimate's rounding decides
/// only how many tests that takes (two, almost always), never which pixels are covered.
///
/// A big triangle's box holds about as many centres outside it as inside, each tested
/// four times; a run costs a few tests per edge and row instead. The depth pre-pass uses
/// runs for outlines at least [`super::depth`]'s `RUN_MIN_WIDTH` pixels wide: on the
/// low-poly vase (192 triangles) seen at 1024² (`cargo bench --bench kernels --
/// first_hit_buffer`, one thread) the buffer takes 3.1-4.0 ms instead of 5.2-5.7. The
/// demo's 15,552 triangles cover 9 pixels each at 768², with boxes three times that, and
/// scan as fast either way.
#[inline]
pub(super) fn covered_run(edges: &[RowEdge; 4], first: u32, last: u32) -> Option<(u32, u32)> {
    covered_run_from(edges, edges.map(|e| e.crossing()), first, last)
}

/// [`covered_run`] from estimates `crossings` of where the edges cross the row.
#[inline]
fn covered_run_from(
    edges: &[RowEdge; 4],
    crossings: [f32; 4],
    first: u32,
    last: u32,
) -> Option<(u32, u32)> {
    let (mut lo, mut hi) = (first as i64, last as i64);
    for (edge, crossing) in edges.iter().zip(crossings) {
        if edge.slope == 0.0 || edge.slope.is_nan() {
            // Horizontal (or not a number): the same answer for every centre of the row.
            if !edge.covers_pixel(lo) {
                return None;
            }
            continue;
        }
        // The first centre past the crossing (x + 0.5 ≥ crossing), to the nearest pixel.
        let past = (crossing + 0.5) as i64;
        // With the function falling along x (a rising edge), its positive side is the
        // part of the row before the crossing.
        if (edge.slope > 0.0) == edge.positive {
            hi = last_covered(edge, past - 1, lo, hi);
        } else {
            lo = first_covered(edge, past, lo, hi);
        }
        if lo > hi {
            return None;
        }
    }
    Some((lo as u32, hi as u32))
}

/// The first pixel of `lo..=hi` that `edge` covers (`hi + 1` for none), for an edge that
/// covers every pixel from some pixel on.
#[inline]
fn first_covered(edge: &RowEdge, estimate: i64, lo: i64, hi: i64) -> i64 {
    let mut x = estimate.clamp(lo, hi + 1);
    while x > lo && edge.covers_pixel(x - 1) {
        x -= 1;
    }
    while x <= hi && !edge.covers_pixel(x) {
        x += 1;
    }
    x
}

/// The last pixel of `lo..=hi` that `edge` covers (`lo - 1` for none), for an edge that
/// covers every pixel before some pixel.
#[inline]
fn last_covered(edge: &RowEdge, estimate: i64, lo: i64, hi: i64) -> i64 {
    let mut x = estimate.clamp(lo - 1, hi);
    while x < hi && edge.covers_pixel(x + 1) {
        x += 1;
    }
    while x >= lo && !edge.covers_pixel(x) {
        x -= 1;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The run found from the crossings, and from crossings estimated badly, against a
    /// test of every centre in the box.
    fn check_rows(corners: &[Vec2], width: u32, rows: u32) -> usize {
        let count = corners.len();
        let area: f32 = (0..count)
            .map(|i| corners[i].perp_dot(corners[(i + 1) % count]))
            .sum();
        let sign = if area == 0.0 { 1.0 } else { area.signum() };
        let mut edges = [Edge::EVERYWHERE; 4];
        for (i, edge) in edges.iter_mut().enumerate().take(count) {
            *edge = Edge::new(corners[i], corners[(i + 1) % count], sign);
        }
        let mut covered = 0;
        for y in 0..rows {
            let row = edges.map(|e| e.along_row(y as f32 + 0.5));
            let tested: Vec<u32> = (0..width)
                .filter(|&x| row.iter().all(|e| e.covers(x as f32 + 0.5)))
                .collect();
            // The crossings are estimates: however far off, the run must not change.
            for error in [0.0, -3.0, 3.0, f32::NAN, f32::INFINITY] {
                let off = row.map(|e| e.crossing() + error);
                let run = covered_run_from(&row, off, 0, width - 1);
                let from_run: Vec<u32> = run.map_or(Vec::new(), |(a, b)| (a..=b).collect());
                assert_eq!(
                    from_run, tested,
                    "row {y} of outline {corners:?}, crossings off by {error}"
                );
            }
            covered += tested.len();
        }
        covered
    }

    #[test]
    fn runs_hold_exactly_the_centres_the_edge_tests_cover() {
        // Triangles both ways round, slivers, horizontal and vertical edges, corners and
        // edges on pixel centres, quads, outlines outside the grid and degenerate ones.
        let v = Vec2::new;
        let fixed: Vec<Vec<Vec2>> = vec![
            vec![v(1.0, 1.0), v(20.0, 3.0), v(7.0, 18.0)],
            vec![v(7.0, 18.0), v(20.0, 3.0), v(1.0, 1.0)],
            vec![v(0.5, 0.5), v(10.5, 0.5), v(0.5, 10.5)],
            vec![v(0.5, 0.5), v(10.5, 10.5), v(20.5, 0.5)],
            vec![v(2.5, 1.0), v(2.5, 19.0), v(3.5, 10.0)],
            vec![v(0.0, 5.0), v(31.0, 5.2), v(31.0, 5.3)],
            vec![v(-5.0, -3.0), v(40.0, 2.0), v(12.0, 30.0), v(-8.0, 15.0)],
            vec![v(3.0, 3.0), v(3.0, 3.0), v(9.0, 9.0)],
            vec![v(-10.0, 2.0), v(-1.0, 4.0), v(-4.0, 12.0)],
            vec![v(4.5, 2.5), v(4.5, 9.5), v(4.5, 14.5)],
        ];
        let mut covered = 0;
        for outline in &fixed {
            covered += check_rows(outline, 32, 24);
        }
        // Pseudo-random triangles and quads, some on the half-pixel lattice where centres
        // lie exactly on edges.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        for k in 0..4000 {
            let n = 3 + k % 2;
            let outline: Vec<Vec2> = (0..n)
                .map(|_| {
                    let p = v(next() * 40.0 - 4.0, next() * 30.0 - 3.0);
                    if k % 3 == 0 {
                        (p * 2.0).round() / 2.0
                    } else {
                        p
                    }
                })
                .collect();
            covered += check_rows(&outline, 32, 24);
        }
        // The check compared real runs, not only empty rows.
        assert!(covered > 100_000, "only {covered} centres covered");
    }
}
