//! The viewer's camera controls as CS184's GUI has them: orbit around a target, pan, zoom.
//!
//! The camera sits on a sphere around `target` in CS184's spherical coordinates: φ is the angle
//! from +Y (the up axis), θ the angle around it from +Z toward +X, so the direction from the
//! target to the eye is (sin φ sin θ, cos φ, sin φ cos θ) and the eye is `target + r·that`. The
//! camera looks at the target with +Y up, exactly as [`Camera::cs184`] places it.
//!
//! Mouse deltas are in image pixels, x to the right and y down:
//! - [`Orbit::rotate`]: a drag across the whole image width turns θ by π, across the height
//!   turns φ by π (CS184: `rotate_by(-dy·π/H, -dx·π/W)`); φ stays inside (0, π).
//! - [`Orbit::pan`]: the target and eye move in the image plane so the point at the target's
//!   depth follows the mouse.
//! - [`Orbit::zoom`]: each wheel step scales r by 0.9 (in) or 1/0.9 (out), within
//!   [`Orbit::min_r`, `Orbit::max_r`].
use pathtracer_math::{Bounds3, Vec2, Vec3};
use pathtracer_render::Camera;
use std::f32::consts::PI;

/// Smallest distance of φ from the poles (radians), where the Y-up basis degenerates.
const POLE_EPS: f32 = 1e-3;

/// The orbit state of the viewer's camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orbit {
    /// The point orbited and looked at.
    pub target: Vec3,
    /// Angle from +Y, radians, in (0, π).
    pub phi: f32,
    /// Angle around +Y from +Z toward +X, radians.
    pub theta: f32,
    /// Distance from the target to the eye.
    pub r: f32,
    /// Closest zoom.
    pub min_r: f32,
    /// Farthest zoom.
    pub max_r: f32,
}

impl Orbit {
    /// The orbit through `camera`'s eye around its target; the zoom range is r/50 … 20·r.
    #[must_use]
    pub fn from_camera(camera: &Camera) -> Self {
        let d = camera.eye - camera.target;
        let r = d.length().max(1e-6);
        let c = d / r;
        let phi = c.y.clamp(-1.0, 1.0).acos().clamp(POLE_EPS, PI - POLE_EPS);
        let theta = c.x.atan2(c.z);
        Self { target: camera.target, phi, theta, r, min_r: r / 50.0, max_r: 20.0 * r }
    }

    /// Unit direction from the target to the eye.
    #[must_use]
    pub fn direction(&self) -> Vec3 {
        let (sp, cp) = self.phi.sin_cos();
        let (st, ct) = self.theta.sin_cos();
        Vec3::new(sp * st, cp, sp * ct)
    }

    /// The eye position.
    #[must_use]
    pub fn eye(&self) -> Vec3 {
        self.target + self.r * self.direction()
    }

    /// Camera-to-world basis (right, up, back) looking at the target with +Y up.
    #[must_use]
    pub fn basis(&self) -> [Vec3; 3] {
        let back = self.direction();
        let right = Vec3::Y.cross(back).normalize();
        [right, back.cross(right), back]
    }

    /// `base` (size, field of view, lens) moved to this orbit's eye, target and orientation.
    #[must_use]
    pub fn apply(&self, base: &Camera) -> Camera {
        Camera { eye: self.eye(), target: self.target, basis: self.basis(), ..base.clone() }
    }

    /// Orbits by a mouse drag of (dx, dy) pixels on a `width × height` image.
    pub fn rotate(&mut self, dx: f32, dy: f32, width: u32, height: u32) {
        self.phi = (self.phi - dy * PI / height.max(1) as f32).clamp(POLE_EPS, PI - POLE_EPS);
        self.theta = (self.theta - dx * PI / width.max(1) as f32).rem_euclid(2.0 * PI);
    }

    /// Pans by a drag of (dx, dy) pixels with the screen `screen_dist` pixels from the eye.
    pub fn pan(&mut self, dx: f32, dy: f32, screen_dist: f64) {
        let [right, up, _] = self.basis();
        let scale = self.r / screen_dist.max(1e-9) as f32;
        self.target += scale * (-dx * right + dy * up);
    }

    /// Zooms by `steps` wheel steps (positive: closer).
    pub fn zoom(&mut self, steps: f32) {
        self.r = (self.r * 0.9f32.powf(steps)).clamp(self.min_r, self.max_r);
    }
}

/// The 12 edges of `b` as seen by `camera`, in image pixels (x right, y down), each
/// `[x0, y0, x1, y1]`; the parts of edges behind the eye are clipped off (at a plane just in
/// front of it), edges wholly behind it are left out.
#[must_use]
pub fn project_box(camera: &Camera, b: &Bounds3) -> Vec<[f32; 4]> {
    const NEAR: f32 = 1e-4;
    let [right, up, back] = camera.basis;
    let corner = |i: usize| {
        let p = Vec3::new(
            if i & 1 == 0 { b.min.x } else { b.max.x },
            if i & 2 == 0 { b.min.y } else { b.max.y },
            if i & 4 == 0 { b.min.z } else { b.max.z },
        );
        let d = p - camera.eye;
        // Camera space: x right, y up, z the depth in front of the eye.
        Vec3::new(d.dot(right), d.dot(up), -d.dot(back))
    };
    let sd = camera.screen_dist as f32;
    let to_pixel =
        |c: Vec3| Vec2::new(0.5 * camera.width as f32 + sd * c.x / c.z, 0.5 * camera.height as f32 - sd * c.y / c.z);
    let mut out = Vec::with_capacity(12);
    for i in 0..8usize {
        for axis in [1usize, 2, 4] {
            if i & axis != 0 {
                continue;
            }
            let (mut a, mut c) = (corner(i), corner(i | axis));
            if a.z < NEAR && c.z < NEAR {
                continue;
            }
            if a.z < NEAR {
                a = a + (c - a) * ((NEAR - a.z) / (c.z - a.z));
            } else if c.z < NEAR {
                c = c + (a - c) * ((NEAR - c.z) / (a.z - c.z));
            }
            let (p, q) = (to_pixel(a), to_pixel(c));
            out.push([p.x, p.y, q.x, q.y]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        let b = Bounds3::from_points(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 2.0, 1.0));
        Camera::cs184(None, b, 400, 300)
    }

    #[test]
    fn the_orbit_of_a_cs184_camera_reproduces_it() {
        let c = camera();
        let o = Orbit::from_camera(&c);
        let back = o.apply(&c);
        assert!((back.eye - c.eye).length() < 1e-4, "{} vs {}", back.eye, c.eye);
        for (a, b) in back.basis.iter().zip(&c.basis) {
            assert!((*a - *b).length() < 1e-5);
        }
        // The image centre looks at the target.
        let d = back.generate_ray(Vec2::new(200.0, 150.0)).d;
        assert!((d - (o.target - back.eye).normalize()).length() < 1e-5);
    }

    #[test]
    fn rotating_keeps_the_distance_and_the_target_at_the_centre() {
        let c = camera();
        let mut o = Orbit::from_camera(&c);
        let (t0, r0) = (o.target, o.r);
        // Half the width: θ turns by π/2.
        let theta0 = o.theta;
        o.rotate(200.0, 0.0, 400, 300);
        assert!(((theta0 - o.theta).rem_euclid(2.0 * PI) - PI / 2.0).abs() < 1e-5);
        o.rotate(-37.0, 55.0, 400, 300);
        assert_eq!(o.target, t0);
        assert!(((o.eye() - o.target).length() - r0).abs() < 1e-4);
        let moved = o.apply(&c);
        let d = moved.generate_ray(Vec2::new(200.0, 150.0)).d;
        assert!((d - (t0 - moved.eye).normalize()).length() < 1e-5);
        // Dragging down far past the pole stops short of it: the basis stays orthonormal.
        o.rotate(0.0, -10_000.0, 400, 300);
        assert!(o.phi > 0.0 && o.phi < PI);
        let [r, u, b] = o.basis();
        assert!(r.is_finite() && (r.cross(u) - b).length() < 1e-4);
    }

    #[test]
    fn panning_moves_the_target_point_with_the_mouse() {
        let c = camera();
        let mut o = Orbit::from_camera(&c);
        let t0 = o.target;
        o.pan(30.0, -20.0, c.screen_dist);
        let moved = o.apply(&c);
        // The old target now projects 30 px right and 20 px up of the centre.
        let edges = project_box(&moved, &Bounds3::from_points(t0, t0));
        let [x, y, ..] = edges[0];
        assert!((x - 230.0).abs() < 1e-2 && (y - 130.0).abs() < 1e-2, "({x}, {y})");
        assert!(((moved.eye - o.target).length() - o.r).abs() < 1e-4);
    }

    #[test]
    fn zoom_is_bounded() {
        let mut o = Orbit::from_camera(&camera());
        let r0 = o.r;
        o.zoom(1.0);
        assert!((o.r - 0.9 * r0).abs() < 1e-5);
        o.zoom(-1.0);
        assert!((o.r - r0).abs() < 1e-4);
        o.zoom(1000.0);
        assert_eq!(o.r, o.min_r);
        o.zoom(-1e4);
        assert_eq!(o.r, o.max_r);
    }

    #[test]
    fn saving_the_camera_and_reading_it_back_gives_the_same_view() {
        let c = camera();
        let mut o = Orbit::from_camera(&c);
        o.rotate(57.0, -31.0, 400, 300);
        o.pan(12.0, 7.0, c.screen_dist);
        o.zoom(2.0);
        let mut moved = o.apply(&c);
        moved.lens.radius = 0.05;
        moved.lens.focal_distance = 3.5;
        let text = moved.to_cs184_settings(0.01, 100.0);
        let back = Camera::from_cs184_settings(&text, 400, 300).unwrap();
        for p in [Vec2::new(0.0, 0.0), Vec2::new(200.0, 150.0), Vec2::new(399.0, 17.0)] {
            let (a, b) = (moved.generate_ray(p), back.generate_ray(p));
            assert!((a.o - b.o).length() < 1e-4 && (a.d - b.d).length() < 1e-5, "{p}");
        }
        assert_eq!(back.lens.radius, 0.05);
        assert_eq!(back.lens.focal_distance, 3.5);
        let o2 = Orbit::from_camera(&back);
        assert!((o2.phi - o.phi).abs() < 1e-4 && (o2.r - o.r).abs() < 1e-4);
        assert!((o2.theta - o.theta).rem_euclid(2.0 * PI).min((o.theta - o2.theta).rem_euclid(2.0 * PI)) < 1e-4);
    }

    #[test]
    fn boxes_project_where_their_corners_are_and_clip_behind_the_eye() {
        let c = camera();
        // A box around the target: all 12 edges, all inside the image.
        let t = c.target;
        let edges = project_box(&c, &Bounds3::from_points(t - Vec3::splat(0.1), t + Vec3::splat(0.1)));
        assert_eq!(edges.len(), 12);
        assert!(edges.iter().flatten().all(|v| (0.0..400.0).contains(v)));
        // A box wholly behind the eye: nothing.
        let behind = c.eye + 5.0 * c.basis[2];
        assert!(project_box(&c, &Bounds3::from_points(behind, behind + Vec3::splat(0.1))).is_empty());
        // A box around the eye: clipped, still some edges, all finite.
        let around = project_box(&c, &Bounds3::from_points(c.eye - Vec3::splat(1.0), c.eye + Vec3::splat(1.0)));
        assert!(!around.is_empty() && around.len() < 12 && around.iter().flatten().all(|v| v.is_finite()));
    }
}
