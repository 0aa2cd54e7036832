//! The nearest depth over square blocks of a depth image, for every power-of-two block side: a
//! lower bound on what any window of the image reads, so that a free-space check can pass a
//! window at a glance instead of reading each of its pixels. Pure.

/// Block minima of one image of readings: for a free-space check, the depth up to which each
/// pixel shows its ray free ([`readings`](super::classify::readings)).
#[derive(Clone, Debug, PartialEq)]
pub struct NearestDepth {
    /// Level l (from 0) holds blocks of 2^(l+1) pixels a side: (columns, rows, minima row-major).
    levels: Vec<(usize, usize, Vec<f32>)>,
}

impl NearestDepth {
    pub fn new(readings: &[f32], width: usize, height: usize) -> Self {
        assert_eq!(readings.len(), width * height, "an image of {width} × {height} pixels");
        let mut levels: Vec<(usize, usize, Vec<f32>)> = Vec::new();
        let (mut w, mut h) = (width, height);
        while w > 1 || h > 1 {
            let (nw, nh) = (w.div_ceil(2), h.div_ceil(2));
            let below = levels.last().map(|l| &l.2);
            let value = |x: usize, y: usize| match below {
                None => readings[y * width + x],
                Some(b) => b[y * w + x],
            };
            let mut minima = Vec::with_capacity(nw * nh);
            for y in 0..nh {
                for x in 0..nw {
                    let (x0, y0) = (2 * x, 2 * y);
                    let mut m = value(x0, y0);
                    for (dx, dy) in [(1, 0), (0, 1), (1, 1)] {
                        if x0 + dx < w && y0 + dy < h {
                            m = m.min(value(x0 + dx, y0 + dy));
                        }
                    }
                    minima.push(m);
                }
            }
            levels.push((nw, nh, minima));
            (w, h) = (nw, nh);
        }
        Self { levels }
    }

    /// A depth that no pixel of columns `u0..=u1`, rows `v0..=v1` reads less than: the least
    /// of the (at most 2 × 2) smallest blocks that cover the window. `None` for an image of one
    /// pixel.
    pub fn lower_bound(&self, (u0, v0): (usize, usize), (u1, v1): (usize, usize)) -> Option<f32> {
        let level = (1..=self.levels.len()).find(|&l| (u1 >> l) - (u0 >> l) <= 1 && (v1 >> l) - (v0 >> l) <= 1)?;
        let (columns, _, minima) = &self.levels[level - 1];
        let mut least = f32::INFINITY;
        for y in v0 >> level..=v1 >> level {
            for x in u0 >> level..=u1 >> level {
                least = least.min(minima[y * columns + x]);
            }
        }
        Some(least)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_bound_is_at_most_every_pixel_of_the_window_and_often_equal() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (w, h) = (83, 61);
        let depth: Vec<f32> = (0..w * h).map(|_| if rng.random::<f32>() < 0.1 { 0.0 } else { rng.random_range(0.2..3.0) }).collect();
        let nearest = NearestDepth::new(&depth, w, h);
        let mut tight = 0;
        for _ in 0..5000 {
            let (u0, v0) = (rng.random_range(0..w), rng.random_range(0..h));
            let (u1, v1) = (rng.random_range(u0..w), rng.random_range(v0..h));
            let least = (v0..=v1).flat_map(|v| (u0..=u1).map(move |u| (u, v))).map(|(u, v)| depth[v * w + u]).fold(f32::INFINITY, f32::min);
            let bound = nearest.lower_bound((u0, v0), (u1, v1)).unwrap();
            assert!(bound <= least, "window ({u0}, {v0})..=({u1}, {v1}): bound {bound} above the least pixel {least}");
            tight += (bound == least) as usize;
        }
        assert!(tight > 1000, "only {tight} of 5000 bounds were the window's own minimum");
        assert_eq!(NearestDepth::new(&[4.0, 2.0, 1.0, 3.0], 2, 2).lower_bound((1, 0), (1, 1)), Some(1.0));
    }
}
