//! Neighbour handling: a uniform cell grid that finds every pair of discs closer than a
//! cutoff in O(N), and compressed per-disc adjacency lists for the fixed-order force gather.

use glam::DVec2;

/// Every pair `(i, j)`, `i < j`, with `|x_i − x_j| < cutoff` and `accept(i, j)`, sorted.
pub fn pairs_within(
    positions: &[DVec2],
    cutoff: f64,
    mut accept: impl FnMut(u32, u32) -> bool,
) -> Vec<(u32, u32)> {
    if positions.is_empty() {
        return Vec::new();
    }
    let (mut lo, mut hi) = (positions[0], positions[0]);
    for p in positions {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let cell = cutoff;
    let nx = (((hi.x - lo.x) / cell).floor() as usize + 1).max(1);
    let ny = (((hi.y - lo.y) / cell).floor() as usize + 1).max(1);
    let cell_of = |p: DVec2| -> (usize, usize) {
        let cx = (((p.x - lo.x) / cell) as usize).min(nx - 1);
        let cy = (((p.y - lo.y) / cell) as usize).min(ny - 1);
        (cx, cy)
    };
    // Counting sort of discs into cells.
    let mut start = vec![0u32; nx * ny + 1];
    for p in positions {
        let (cx, cy) = cell_of(*p);
        start[cy * nx + cx + 1] += 1;
    }
    for k in 0..nx * ny {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut items = vec![0u32; positions.len()];
    for (i, p) in positions.iter().enumerate() {
        let (cx, cy) = cell_of(*p);
        let slot = &mut fill[cy * nx + cx];
        items[*slot as usize] = i as u32;
        *slot += 1;
    }
    let cutoff2 = cutoff * cutoff;
    let mut pairs = Vec::new();
    for (i, p) in positions.iter().enumerate() {
        let (cx, cy) = cell_of(*p);
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let (x, y) = (cx as i64 + dx, cy as i64 + dy);
                if x < 0 || y < 0 || x >= nx as i64 || y >= ny as i64 {
                    continue;
                }
                let c = y as usize * nx + x as usize;
                for &j in &items[start[c] as usize..start[c + 1] as usize] {
                    if j as usize <= i {
                        continue;
                    }
                    if positions[j as usize].distance_squared(*p) < cutoff2 && accept(i as u32, j) {
                        pairs.push((i as u32, j));
                    }
                }
            }
        }
    }
    pairs.sort_unstable();
    pairs
}

/// Per-disc lists of the pairs a disc belongs to, in pair order. Entry `e` encodes the pair
/// index `e >> 1` and whether the disc is the pair's second member (`e & 1`).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Adjacency {
    pub start: Vec<u32>,
    pub entries: Vec<u32>,
}

impl Adjacency {
    pub fn build(discs: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> Self {
        let mut start = vec![0u32; discs + 1];
        for (i, j) in pairs.clone() {
            start[i as usize + 1] += 1;
            start[j as usize + 1] += 1;
        }
        for k in 0..discs {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut entries = vec![0u32; start[discs] as usize];
        for (p, (i, j)) in pairs.enumerate() {
            entries[fill[i as usize] as usize] = (p as u32) << 1;
            fill[i as usize] += 1;
            entries[fill[j as usize] as usize] = ((p as u32) << 1) | 1;
            fill[j as usize] += 1;
        }
        Adjacency { start, entries }
    }

    #[inline]
    pub fn of(&self, disc: usize) -> &[u32] {
        &self.entries[self.start[disc] as usize..self.start[disc + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_pairs_equal_brute_force_pairs() {
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let positions: Vec<DVec2> = (0..500).map(|_| DVec2::new(next(), next())).collect();
        let cutoff = 0.07;
        let grid = pairs_within(&positions, cutoff, |_, _| true);
        let mut brute = Vec::new();
        for i in 0..positions.len() {
            for j in i + 1..positions.len() {
                if positions[i].distance(positions[j]) < cutoff {
                    brute.push((i as u32, j as u32));
                }
            }
        }
        assert_eq!(grid, brute);
    }
}
