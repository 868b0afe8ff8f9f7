//! Gutter dilation: filling texels outside the covered set from their covered neighbours.
//!
//! Used twice: for texels no painting covers (filled so filtering shows no holes, but kept
//! marked in the coverage output, SPEC "Semantics"), and for the gutter around charts so
//! that bilinear taps and mip levels never read background. The fill grows outwards one
//! ring at a time; each new texel takes the mean of its already-filled 8-neighbours, which
//! continues colours smoothly across the gutter.

use glam::Vec4;

/// Fills every texel with `filled[i] == false` that is connected to a filled texel within
/// `max_rings` rings (all of them when `None`). Returns how many texels were filled.
pub fn dilate(
    values: &mut [Vec4],
    filled: &mut [bool],
    width: usize,
    height: usize,
    max_rings: Option<usize>,
) -> usize {
    assert_eq!(values.len(), width * height);
    assert_eq!(filled.len(), width * height);
    let neighbours = |i: usize| {
        let (x, y) = ((i % width) as i64, (i / width) as i64);
        (-1i64..=1)
            .flat_map(move |dy| (-1i64..=1).map(move |dx| (x + dx, y + dy)))
            .filter(move |&(nx, ny)| {
                (nx, ny) != (x, y) && nx >= 0 && ny >= 0 && nx < width as i64 && ny < height as i64
            })
            .map(move |(nx, ny)| ny as usize * width + nx as usize)
    };
    // The frontier: unfilled texels next to a filled one.
    let mut frontier: Vec<usize> = (0..values.len())
        .filter(|&i| !filled[i] && neighbours(i).any(|n| filled[n]))
        .collect();
    let mut queued = vec![false; values.len()];
    for &i in &frontier {
        queued[i] = true;
    }
    let mut total = 0;
    let mut ring = 0;
    while !frontier.is_empty() && max_rings.is_none_or(|m| ring < m) {
        // Compute the whole ring before marking it, so each ring reads only earlier rings.
        let ring_values: Vec<Vec4> = frontier
            .iter()
            .map(|&i| {
                let (sum, count) = neighbours(i)
                    .filter(|&n| filled[n])
                    .fold((Vec4::ZERO, 0.0), |(s, c), n| (s + values[n], c + 1.0));
                sum / count
            })
            .collect();
        let mut next = Vec::new();
        for (&i, v) in frontier.iter().zip(ring_values) {
            values[i] = v;
            filled[i] = true;
        }
        for &i in &frontier {
            for n in neighbours(i) {
                if !filled[n] && !queued[n] {
                    queued[n] = true;
                    next.push(n);
                }
            }
        }
        total += frontier.len();
        frontier = next;
        ring += 1;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fills_outward_from_the_covered_texels() {
        let (w, h) = (5, 3);
        let mut values = vec![Vec4::ZERO; w * h];
        let mut filled = vec![false; w * h];
        values[7] = Vec4::ONE;
        filled[7] = true;
        assert_eq!(dilate(&mut values, &mut filled, w, h, Some(1)), 8);
        assert!(filled.iter().filter(|f| !**f).count() == 6);
        assert_eq!(dilate(&mut values, &mut filled, w, h, None), 6);
        assert!(values.iter().all(|v| *v == Vec4::ONE));
    }

    #[test]
    fn nothing_to_fill_from_leaves_everything_alone() {
        let mut values = vec![Vec4::ZERO; 4];
        let mut filled = vec![false; 4];
        assert_eq!(dilate(&mut values, &mut filled, 2, 2, None), 0);
    }
}
