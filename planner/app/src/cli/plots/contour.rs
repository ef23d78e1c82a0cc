//! Level lines of a function sampled on a grid (marching squares).

/// A line segment between two points.
pub type Segment = [(f64, f64); 2];

/// The segments where `f` crosses `level`; `f[i][j]` is the value at (`xs[i]`, `ys[j]`).
/// Cells with a non-finite corner are skipped; a saddle cell is split by its centre's side.
pub fn level_segments(xs: &[f64], ys: &[f64], f: &[Vec<f64>], level: f64) -> Vec<Segment> {
    let mut out = Vec::new();
    for i in 0..xs.len().saturating_sub(1) {
        for j in 0..ys.len().saturating_sub(1) {
            // corners counter-clockwise from (i, j)
            let c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let v = c.map(|(a, b)| f[a][b] - level);
            if v.iter().any(|x| !x.is_finite()) {
                continue;
            }
            // where each edge k (corner k → k + 1) crosses the level, if it does
            let cross = |k: usize| -> Option<(f64, f64)> {
                let (p, q) = (k, (k + 1) % 4);
                if (v[p] > 0.0) == (v[q] > 0.0) {
                    return None;
                }
                let s = v[p] / (v[p] - v[q]);
                let (pa, pb) = c[p];
                let (qa, qb) = c[q];
                Some((
                    xs[pa] + s * (xs[qa] - xs[pa]),
                    ys[pb] + s * (ys[qb] - ys[pb]),
                ))
            };
            let hits: Vec<(usize, (f64, f64))> =
                (0..4).filter_map(|k| cross(k).map(|p| (k, p))).collect();
            match hits.as_slice() {
                [(_, a), (_, b)] => out.push([*a, *b]),
                [(k0, a), (_, b), (_, c2), (_, d)] => {
                    // a saddle: crossings on edges 0-1, 1-2, 2-3, 3-0. If the centre is on the
                    // side of corners 0 and 2, they connect through it and corners 1 and 3 are
                    // cut off alone (segments around them); otherwise the reverse.
                    debug_assert_eq!(*k0, 0);
                    let centre = v.iter().sum::<f64>() / 4.0;
                    if (centre > 0.0) == (v[0] > 0.0) {
                        out.push([*a, *b]);
                        out.push([*c2, *d]);
                    } else {
                        out.push([*a, *d]);
                        out.push([*b, *c2]);
                    }
                }
                _ => {}
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_level_lies_on_the_circle() {
        let xs: Vec<f64> = (0..41).map(|k| -2.0 + 0.1 * f64::from(k)).collect();
        let f: Vec<Vec<f64>> = xs
            .iter()
            .map(|x| xs.iter().map(|y| (x * x + y * y).sqrt()).collect())
            .collect();
        let segs = level_segments(&xs, &xs, &f, 1.0);
        assert!(segs.len() > 40, "{} segments", segs.len());
        for p in segs.iter().flatten() {
            let r = (p.0 * p.0 + p.1 * p.1).sqrt();
            assert!((r - 1.0).abs() < 0.01, "point at radius {r}");
        }
    }

    /// f = (x − ½)(y − ½) + c on the unit square: corners 0 and 2 are positive (+¼ + c), 1 and 3
    /// negative (−¼ + c), the centre is c. Level 0 with c > 0 joins corners 0 and 2, so the
    /// segments cut off corners 1 and 3; with c < 0 they cut off corners 0 and 2.
    #[test]
    fn a_saddle_is_split_by_the_side_of_its_centre() {
        let xs = [0.0, 1.0];
        for (c, cut_off) in [
            (0.05, [(1.0, 0.0), (0.0, 1.0)]),
            (-0.05, [(0.0, 0.0), (1.0, 1.0)]),
        ] {
            let f: Vec<Vec<f64>> = xs
                .iter()
                .map(|x| xs.iter().map(|y| (x - 0.5) * (y - 0.5) + c).collect())
                .collect();
            let segs = level_segments(&xs, &xs, &f, 0.0);
            assert_eq!(segs.len(), 2);
            // each segment's two ends lie on the two edges that meet at one cut-off corner
            for corner in cut_off {
                let near = |p: &(f64, f64)| {
                    (p.0 - corner.0).abs() < 1e-12 || (p.1 - corner.1).abs() < 1e-12
                };
                assert!(
                    segs.iter().any(|s| {
                        let on_x = |p: &(f64, f64)| (p.0 - corner.0).abs() < 1e-12;
                        let on_y = |p: &(f64, f64)| (p.1 - corner.1).abs() < 1e-12;
                        near(&s[0])
                            && near(&s[1])
                            && (on_x(&s[0]) != on_x(&s[1]) || on_y(&s[0]) != on_y(&s[1]))
                    }),
                    "c = {c}: no segment around corner {corner:?} in {segs:?}"
                );
            }
        }
    }

    #[test]
    fn no_segments_where_the_level_is_not_crossed_or_values_are_missing() {
        let xs = [0.0, 1.0, 2.0];
        let f = vec![
            vec![0.0, 0.0, 0.0],
            vec![0.0, f64::NAN, 5.0],
            vec![0.0, 0.0, 0.0],
        ];
        assert!(level_segments(&xs, &xs, &f, 1.0).is_empty());
        assert!(level_segments(&xs, &xs, &f, -1.0).is_empty());
    }
}
