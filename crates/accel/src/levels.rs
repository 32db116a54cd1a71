//! Read-only views of a [`Bvh`]'s levels, for visualisation (the viewer's BVH view, CS184's
//! visualizer).
//!
//! Depth counts 4-wide nodes: the root is at depth 0, its children at depth 1, and so on. A
//! leaf above the requested depth stands for itself, so the boxes at any depth together hold
//! every primitive exactly once.
use crate::bvh::{Bvh, META_COUNT, META_EMPTY, META_INTERIOR, WIDTH};
use pathtracer_math::Bounds3;

impl Bvh {
    /// Depth of the deepest node (0 for a tree that is a single leaf or empty).
    #[must_use]
    pub fn depth(&self) -> usize {
        if self.is_empty() {
            return 0;
        }
        let mut deepest = 0;
        let mut stack = vec![(self.root.0, self.root.1, 0usize)];
        while let Some((child, meta, depth)) = stack.pop() {
            deepest = deepest.max(depth);
            if meta == META_INTERIOR {
                let n = &self.nodes[child as usize];
                for i in 0..WIDTH {
                    if n.meta[i] != META_EMPTY {
                        stack.push((n.child[i], n.meta[i], depth + 1));
                    }
                }
            }
        }
        deepest
    }

    /// The boxes of the nodes at `depth` (and of the leaves above it), each with the number of
    /// primitives below it, in depth-first order. The counts sum to [`Bvh::len`].
    #[must_use]
    pub fn boxes_at_depth(&self, depth: usize) -> Vec<(Bounds3, u32)> {
        let mut out = Vec::new();
        if self.is_empty() {
            return out;
        }
        let mut stack = vec![(self.root.0, self.root.1, self.bounds, 0usize)];
        while let Some((child, meta, bounds, d)) = stack.pop() {
            if meta != META_INTERIOR {
                out.push((bounds, meta & META_COUNT));
            } else if d == depth {
                out.push((bounds, self.prims_below(child)));
            } else {
                let n = &self.nodes[child as usize];
                // Pushed in reverse so that children come out in slot order.
                for i in (0..WIDTH).rev() {
                    if n.meta[i] != META_EMPTY {
                        stack.push((n.child[i], n.meta[i], n.child_bounds(i), d + 1));
                    }
                }
            }
        }
        out
    }

    /// Primitives in the leaves below interior node `node`.
    fn prims_below(&self, node: u32) -> u32 {
        let mut total = 0;
        let mut stack = vec![node];
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i as usize];
            for k in 0..WIDTH {
                match n.meta[k] {
                    META_EMPTY => {}
                    META_INTERIOR => stack.push(n.child[k]),
                    m => total += m & META_COUNT,
                }
            }
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use crate::{BuildOptions, Bvh, Shape};
    use pathtracer_math::{Pcg32, Vec3};

    fn random_triangles(n: usize, seed: u64) -> Vec<Shape> {
        let mut rng = Pcg32::new(seed, 1);
        let mut v = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        (0..n)
            .map(|_| {
                let c = 10.0 * v();
                Shape::Triangle([c, c + 0.3 * v(), c + 0.3 * v()])
            })
            .collect()
    }

    #[test]
    fn boxes_at_every_depth_hold_every_primitive_once() {
        let shapes = random_triangles(3000, 7);
        let bvh = Bvh::build(&shapes, &BuildOptions::default());
        let depth = bvh.depth();
        assert!(depth >= 4, "3000 triangles in leaves of at most 16 need depth ≥ 4 in a 4-wide tree, got {depth}");
        assert_eq!(bvh.boxes_at_depth(0), vec![(bvh.bounds(), 3000)]);
        let mut previous = 1;
        for d in 0..=depth + 1 {
            let boxes = bvh.boxes_at_depth(d);
            assert_eq!(boxes.iter().map(|b| b.1).sum::<u32>(), 3000, "depth {d}");
            assert!(boxes.len() >= previous, "depth {d}: fewer boxes than the level above");
            previous = boxes.len();
            // Every primitive's box lies inside one of the boxes of this level.
            for s in &shapes {
                let Shape::Triangle(t) = s else { unreachable!() };
                assert!(
                    boxes.iter().any(|(b, _)| t.iter().all(|p| p.cmpge(b.min).all() && p.cmple(b.max).all())),
                    "depth {d}: a triangle outside every box"
                );
            }
        }
        // Past the deepest level there are only leaves: the same boxes as at the deepest.
        assert_eq!(bvh.boxes_at_depth(depth), bvh.boxes_at_depth(depth + 5));
    }

    #[test]
    fn tiny_and_empty_trees() {
        assert_eq!((Bvh::build(&[], &BuildOptions::default()).depth(), 0), (0, 0));
        assert!(Bvh::build(&[], &BuildOptions::default()).boxes_at_depth(3).is_empty());
        let one = Bvh::build(&random_triangles(1, 3), &BuildOptions::default());
        assert_eq!(one.depth(), 0);
        assert_eq!(one.boxes_at_depth(2).iter().map(|b| b.1).sum::<u32>(), 1);
    }
}
