//! The pinhole camera, placed and framed exactly as CS184's renderer does.
//!
//! CS184 takes only the view direction and the field of view from a scene's camera:
//! 1. c = normalize((T·(0,0,−1,1)).xyz), T the camera node's world transform (Y up) — the
//!    transformed point, used as a direction;
//! 2. the eye is put at centroid + r·c with r = 1.5·|diagonal| of the scene's bounding box
//!    (meshes and spheres, not lights), looking at the centroid, up +Y;
//! 3. the field of view is fitted to an 800×600 window (the narrower axis is widened) and the
//!    distance to the screen, 600 / (2·tan(vFov/2)) pixels, is kept when the output size
//!    changes: `-r 480 360` renders the central 480×360 crop of the 800×600 view.
//!
//! Camera space is right-handed: +x right, +y up, the camera looks down −z.
use pathtracer_math::{Bounds3, DVec3, Ray, Vec2, Vec3};
use pathtracer_scene::CameraDesc;

/// The window CS184 fits the field of view to.
pub const CS184_WINDOW: (u32, u32) = (800, 600);

/// A pinhole camera producing rays through film positions.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: Vec3,
    /// The point looked at.
    pub target: Vec3,
    /// Camera-to-world basis: right, up, back (the camera looks along −back).
    pub basis: [Vec3; 3],
    /// Horizontal field of view of the output image, degrees.
    pub hfov: f64,
    /// Vertical field of view of the output image, degrees.
    pub vfov: f64,
    /// Distance from the eye to the screen, in pixels.
    pub screen_dist: f64,
    /// Output width in pixels.
    pub width: u32,
    /// Output height in pixels.
    pub height: u32,
}

impl Camera {
    /// CS184's camera for a scene with bounding box `bounds`, rendered at `width × height`.
    /// Without a scene camera, the view is from +z with CS184's Cornell-box field of view
    /// (xfov 49.13434°, aspect 4:3).
    #[must_use]
    pub fn cs184(desc: Option<&CameraDesc>, bounds: Bounds3, width: u32, height: u32) -> Self {
        let (mut h, mut v, dir) = match desc {
            Some(d) => {
                let p = d.camera_to_world.transform_point3(DVec3::new(0.0, 0.0, -1.0));
                (d.hfov, d.vfov, p.normalize_or(DVec3::Z))
            }
            None => {
                let h: f64 = 49.134_34;
                (
                    h,
                    2.0 * ((h.to_radians() / 2.0).tan() / (4.0 / 3.0)).atan().to_degrees(),
                    DVec3::Z,
                )
            }
        };
        // Fit to the 800×600 window: widen the narrower axis.
        let (ww, wh) = (f64::from(CS184_WINDOW.0), f64::from(CS184_WINDOW.1));
        let ar = ww / wh;
        let (th, tv) = ((h.to_radians() / 2.0).tan(), (v.to_radians() / 2.0).tan());
        if th / tv < ar {
            h = 2.0 * (tv * ar).atan().to_degrees();
        } else if th / tv > ar {
            v = 2.0 * (th / ar).atan().to_degrees();
        }
        let _ = h;
        let screen_dist = wh / (2.0 * (v.to_radians() / 2.0).tan());

        let (centroid, r) = if bounds.is_empty() {
            (DVec3::ZERO, 1.0)
        } else {
            (bounds.centroid().as_dvec3(), 1.5 * bounds.extent().as_dvec3().length())
        };
        // φ, θ as CS184 computes them; (sin φ sin θ, cos φ, sin φ cos θ) is c itself.
        let phi = dir.y.clamp(-1.0, 1.0).acos();
        let theta = dir.x.atan2(dir.z);
        let to_eye = DVec3::new(phi.sin() * theta.sin(), phi.cos(), phi.sin() * theta.cos());
        let eye = centroid + r * to_eye;
        let back = to_eye.normalize();
        let up_hint = if back.cross(DVec3::Y).length_squared() < 1e-12 {
            DVec3::NEG_Z
        } else {
            DVec3::Y
        };
        let right = up_hint.cross(back).normalize();
        let up = back.cross(right);
        Self {
            eye: eye.as_vec3(),
            target: centroid.as_vec3(),
            basis: [right.as_vec3(), up.as_vec3(), back.as_vec3()],
            hfov: 2.0 * (f64::from(width) / (2.0 * screen_dist)).atan().to_degrees(),
            vfov: 2.0 * (f64::from(height) / (2.0 * screen_dist)).atan().to_degrees(),
            screen_dist,
            width,
            height,
        }
    }

    /// The ray through film position `p` (pixels; (0, 0) is the top-left corner of the image,
    /// x to the right, y down). The direction is unit length.
    #[inline]
    #[must_use]
    pub fn generate_ray(&self, p: Vec2) -> Ray {
        let sd = self.screen_dist as f32;
        let x = (p.x - 0.5 * self.width as f32) / sd;
        let y = (0.5 * self.height as f32 - p.y) / sd;
        let [r, u, b] = self.basis;
        Ray::new(self.eye, (x * r + y * u - b).normalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_camera_looks_from_plus_z_at_the_centroid() {
        let b = Bounds3::from_points(Vec3::splat(-1.0), Vec3::ONE);
        let c = Camera::cs184(None, b, 800, 600);
        assert!((c.eye - Vec3::new(0.0, 0.0, 1.5 * 12f32.sqrt())).length() < 1e-5);
        let centre = c.generate_ray(Vec2::new(400.0, 300.0));
        assert!((centre.d - Vec3::NEG_Z).length() < 1e-6);
        // The right edge of the image is at the horizontal half-angle.
        let edge = c.generate_ray(Vec2::new(800.0, 300.0));
        let half = (edge.d.x / -edge.d.z).atan().to_degrees();
        assert!((f64::from(half) - c.hfov / 2.0).abs() < 1e-3 && (c.hfov - 49.134_34).abs() < 1e-3);
        // y grows downward on the film.
        assert!(c.generate_ray(Vec2::new(400.0, 0.0)).d.y > 0.0);
    }
}
