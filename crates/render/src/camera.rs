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
//!
//! # Thin lens
//! With a [`ThinLens`] of radius R > 0 (`-b`), rays start at a point on the aperture (sampled
//! uniformly by area from the pixel sample's stream) and pass through the point where the
//! pinhole ray meets the plane of focus at distance `focal_distance` (`-d`, measured along the
//! view axis). The image plane is scaled with the focus so the framing does not change.
use pathtracer_math::{Bounds3, DVec3, Ray, Vec2, Vec3, warp};
use pathtracer_scene::CameraDesc;
use std::f32::consts::TAU;

/// The window CS184 fits the field of view to.
pub const CS184_WINDOW: (u32, u32) = (800, 600);

/// The shape of the lens aperture; every shape is sampled uniformly by area.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Aperture {
    /// A disk of radius R (Shirley–Chiu concentric mapping).
    #[default]
    Circle,
    /// A square of half-side R.
    Square,
    /// A regular polygon with circumradius R, one vertex at `rotation` radians from +x.
    Polygon {
        /// Number of sides (≥ 3).
        sides: u32,
        /// Rotation, radians.
        rotation: f32,
    },
}

impl Aperture {
    /// A point of the unit-size aperture (radius, half-side or circumradius 1) from `u`.
    #[must_use]
    pub fn sample(&self, u: Vec2) -> Vec2 {
        match *self {
            Self::Circle => warp::square_to_uniform_disk_concentric(u),
            Self::Square => 2.0 * u - Vec2::ONE,
            Self::Polygon { sides, rotation } => {
                // Pick one of the n equal triangles (centre, v_i, v_i+1), then a uniform point in it.
                let n = sides.max(3);
                let x = u.x * n as f32;
                let i = (x as u32).min(n - 1);
                let ux = x - i as f32;
                let (a0, a1) = (rotation + TAU * i as f32 / n as f32, rotation + TAU * (i + 1) as f32 / n as f32);
                let (v0, v1) = (Vec2::new(a0.cos(), a0.sin()), Vec2::new(a1.cos(), a1.sin()));
                // Barycentrics (b0, b1, b2) of (centre, v1, v0).
                let b = warp::square_to_uniform_triangle(Vec2::new(ux, u.y));
                b.z * v0 + b.y * v1
            }
        }
    }

    /// Area of the unit-size aperture.
    #[must_use]
    pub fn area(&self) -> f32 {
        match *self {
            Self::Circle => std::f32::consts::PI,
            Self::Square => 4.0,
            Self::Polygon { sides, .. } => {
                let n = sides.max(3) as f32;
                0.5 * n * (TAU / n).sin()
            }
        }
    }

    /// Parses `circle`, `square` or `polygon:N[:ROTATION_DEGREES]`.
    ///
    /// # Errors
    /// A message naming what is wrong.
    pub fn parse(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(':').collect();
        match parts.as_slice() {
            ["circle"] => Ok(Self::Circle),
            ["square"] => Ok(Self::Square),
            ["polygon", n, rest @ ..] if rest.len() <= 1 => {
                let sides: u32 = n.parse().map_err(|_| format!("'{n}' is not a number of sides"))?;
                if !(3..=64).contains(&sides) {
                    return Err(format!("a polygon aperture needs 3 to 64 sides, not {sides}"));
                }
                let rotation = match rest {
                    [r] => r.parse::<f32>().map_err(|_| format!("'{r}' is not a rotation in degrees"))?.to_radians(),
                    _ => 0.0,
                };
                Ok(Self::Polygon { sides, rotation })
            }
            _ => Err(format!("unknown aperture '{s}' (use circle, square or polygon:N[:ROTATION])")),
        }
    }
}

/// A thin lens: aperture radius and focus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThinLens {
    /// Aperture radius (`-b`); 0 is a pinhole.
    pub radius: f32,
    /// Distance of the plane of focus along the view axis (`-d`).
    pub focal_distance: f32,
    /// Aperture shape.
    pub aperture: Aperture,
}

impl ThinLens {
    /// A pinhole (everything in focus).
    pub const PINHOLE: Self = Self { radius: 0.0, focal_distance: 1.0, aperture: Aperture::Circle };
}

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
    /// The lens ([`ThinLens::PINHOLE`] unless `-b` is given).
    pub lens: ThinLens,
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
                (h, 2.0 * ((h.to_radians() / 2.0).tan() / (4.0 / 3.0)).atan().to_degrees(), DVec3::Z)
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
        let up_hint = if back.cross(DVec3::Y).length_squared() < 1e-12 { DVec3::NEG_Z } else { DVec3::Y };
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
            lens: ThinLens::PINHOLE,
        }
    }

    /// The camera a scene file places itself (glTF, the native format; not CS184's COLLADA,
    /// see [`Camera::cs184`]): the eye at T·(0,0,0), looking down T's −z, T's y up, with the
    /// vertical field of view kept at the output's height. `target` is put at the distance of
    /// the bounds' centre (the default focal distance).
    #[must_use]
    pub fn from_desc(desc: &CameraDesc, bounds: Bounds3, width: u32, height: u32) -> Self {
        let t = desc.camera_to_world;
        let eye = t.transform_point3(DVec3::ZERO);
        let back = t.transform_vector3(DVec3::Z).normalize_or(DVec3::Z);
        let right = t.transform_vector3(DVec3::X).normalize_or(DVec3::X);
        let up = back.cross(right).normalize_or(DVec3::Y);
        let right = up.cross(back);
        let screen_dist = f64::from(height) / (2.0 * (desc.vfov.to_radians() / 2.0).tan());
        let dist = if bounds.is_empty() { 1.0 } else { (bounds.centroid().as_dvec3() - eye).length().max(1e-3) };
        Self {
            eye: eye.as_vec3(),
            target: (eye - dist * back).as_vec3(),
            basis: [right.as_vec3(), up.as_vec3(), back.as_vec3()],
            hfov: 2.0 * (f64::from(width) / (2.0 * screen_dist)).atan().to_degrees(),
            vfov: 2.0 * (f64::from(height) / (2.0 * screen_dist)).atan().to_degrees(),
            screen_dist,
            width,
            height,
            lens: ThinLens::PINHOLE,
        }
    }

    /// The ray through film position `p` (pixels; (0, 0) is the top-left corner of the image,
    /// x to the right, y down). The direction is unit length.
    #[inline]
    #[must_use]
    pub fn generate_ray(&self, p: Vec2) -> Ray {
        self.generate_ray_lens(p, Vec2::splat(0.5))
    }

    /// The ray through film position `p` from the aperture point chosen by `u_lens` ∈ [0, 1)²
    /// (ignored for a pinhole).
    #[inline]
    #[must_use]
    pub fn generate_ray_lens(&self, p: Vec2, u_lens: Vec2) -> Ray {
        let sd = self.screen_dist as f32;
        let x = (p.x - 0.5 * self.width as f32) / sd;
        let y = (0.5 * self.height as f32 - p.y) / sd;
        let [r, u, b] = self.basis;
        // Camera-space direction with unit depth: (x, y, −1).
        let pinhole = x * r + y * u - b;
        if self.lens.radius <= 0.0 {
            return Ray::new(self.eye, pinhole.normalize());
        }
        let focus = self.eye + self.lens.focal_distance * pinhole;
        let a = self.lens.radius * self.lens.aperture.sample(u_lens);
        let origin = self.eye + a.x * r + a.y * u;
        Ray::new(origin, (focus - origin).normalize())
    }

    /// Distance from the eye to the target point (CS184's default focal distance here).
    #[must_use]
    pub fn target_distance(&self) -> f32 {
        (self.target - self.eye).length()
    }
}

impl Camera {
    /// The camera in CS184's camera-settings text format (what its `D` key writes to
    /// `<scene>_cam_settings.txt`), six lines:
    /// `hFov vFov ar nClip fClip` / `pos target` / `phi theta r minR maxR` / the 3×3
    /// camera-to-world matrix, row by row / `W H screenDist` / `focalDist lensRadius`.
    /// Angles are in degrees; `minR`, `maxR` (CS184's zoom limits) are written as r/10 and 10·r.
    #[must_use]
    pub fn to_cs184_settings(&self, znear: f64, zfar: f64) -> String {
        let c = (self.eye - self.target).normalize_or_zero();
        let r = f64::from((self.eye - self.target).length());
        let phi = f64::from(c.y.clamp(-1.0, 1.0)).acos();
        let theta = f64::from(c.x).atan2(f64::from(c.z));
        let [x, y, z] = self.basis;
        let m = [x.x, y.x, z.x, x.y, y.y, z.y, x.z, y.z, z.z];
        format!(
            "{} {} {} {} {}\n{} {} {} {} {} {}\n{} {} {} {} {}\n{}\n{} {} {}\n{} {}\n",
            self.hfov,
            self.vfov,
            f64::from(self.width) / f64::from(self.height),
            znear,
            zfar,
            self.eye.x,
            self.eye.y,
            self.eye.z,
            self.target.x,
            self.target.y,
            self.target.z,
            phi,
            theta,
            r,
            r / 10.0,
            r * 10.0,
            m.map(|v| v.to_string()).join(" "),
            self.width,
            self.height,
            self.screen_dist,
            self.lens.focal_distance,
            self.lens.radius
        )
    }

    /// Reads CS184's camera-settings format (see [`Camera::to_cs184_settings`]). The position,
    /// target, orientation and screen distance come from the file; the output size is the
    /// caller's (`-r`), with the screen distance kept, as CS184 does, so a different size
    /// crops or widens the same view. Focal distance and lens radius come from the file.
    ///
    /// # Errors
    /// A message naming the line and what is wrong.
    pub fn from_cs184_settings(text: &str, width: u32, height: u32) -> Result<Self, String> {
        let lines: Vec<Vec<f64>> = text
            .lines()
            .filter(|l| !l.trim().is_empty())
            .enumerate()
            .map(|(i, l)| {
                l.split_ascii_whitespace()
                    .map(|t| t.parse::<f64>().map_err(|_| format!("line {}: '{t}' is not a number", i + 1)))
                    .collect::<Result<Vec<_>, _>>()
            })
            .collect::<Result<_, _>>()?;
        let want = [5usize, 6, 5, 9, 3, 2];
        if lines.len() < want.len() {
            return Err(format!("expected 6 lines, found {}", lines.len()));
        }
        for (i, (l, n)) in lines.iter().zip(want).enumerate() {
            if l.len() < n {
                return Err(format!("line {}: expected {n} numbers, found {}", i + 1, l.len()));
            }
            if l.iter().any(|v| !v.is_finite()) {
                return Err(format!("line {}: numbers must be finite", i + 1));
            }
        }
        let v3 = |l: &[f64], k: usize| Vec3::new(l[k] as f32, l[k + 1] as f32, l[k + 2] as f32);
        let (eye, target) = (v3(&lines[1], 0), v3(&lines[1], 3));
        let m = &lines[3];
        let col = |j: usize| Vec3::new(m[j] as f32, m[3 + j] as f32, m[6 + j] as f32);
        let basis = [col(0), col(1), col(2)];
        if basis.iter().any(|b| (b.length() - 1.0).abs() > 1e-3) {
            return Err("line 4: the camera-to-world matrix is not a rotation".into());
        }
        let screen_dist = lines[4][2];
        if !(screen_dist > 0.0) {
            return Err(format!("line 5: screen distance {screen_dist} must be positive"));
        }
        let (focal_distance, radius) = (lines[5][0] as f32, lines[5][1] as f32);
        if !(focal_distance > 0.0) || radius < 0.0 {
            return Err("line 6: the focal distance must be positive and the lens radius not negative".into());
        }
        Ok(Self {
            eye,
            target,
            basis,
            hfov: 2.0 * (f64::from(width) / (2.0 * screen_dist)).atan().to_degrees(),
            vfov: 2.0 * (f64::from(height) / (2.0 * screen_dist)).atan().to_degrees(),
            screen_dist,
            width,
            height,
            lens: ThinLens { radius, focal_distance, aperture: Aperture::Circle },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_placed_camera_looks_where_its_transform_says() {
        let desc =
            CameraDesc::look_at(DVec3::new(1.0, 2.0, 3.0), DVec3::new(1.0, 2.0, -1.0), DVec3::Y, 40.0, 1.5).unwrap();
        let c = Camera::from_desc(&desc, Bounds3::from_points(Vec3::splat(-1.0), Vec3::ONE), 300, 200);
        assert!((c.eye - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-5);
        assert!((c.generate_ray(Vec2::new(150.0, 100.0)).d - Vec3::NEG_Z).length() < 1e-5);
        assert!((c.vfov - 40.0).abs() < 1e-4, "{}", c.vfov);
        // The top edge is up.
        assert!(c.generate_ray(Vec2::new(150.0, 0.0)).d.y > 0.0);
    }

    #[test]
    fn camera_settings_round_trip() {
        let b = Bounds3::from_points(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 1.5, 1.0));
        let mut c = Camera::cs184(None, b, 480, 360);
        c.lens = ThinLens { radius: 0.1, focal_distance: 4.2, aperture: Aperture::Circle };
        let text = c.to_cs184_settings(0.1, 100.0);
        assert_eq!(text.lines().count(), 6);
        let back = Camera::from_cs184_settings(&text, 480, 360).unwrap();
        assert!((back.eye - c.eye).length() < 1e-5 && (back.target - c.target).length() < 1e-5);
        assert!((back.hfov - c.hfov).abs() < 1e-6 && (back.screen_dist - c.screen_dist).abs() < 1e-9);
        for (a, b) in back.basis.iter().zip(&c.basis) {
            assert!((*a - *b).length() < 1e-6);
        }
        assert_eq!(back.lens, c.lens);
        let p = Vec2::new(100.0, 50.0);
        assert!((back.generate_ray(p).d - c.generate_ray(p).d).length() < 1e-5);
        assert!(Camera::from_cs184_settings("1 2 3", 10, 10).unwrap_err().contains("6 lines"));
        let bad = text.replacen("480 360", "480 x", 1);
        assert!(Camera::from_cs184_settings(&bad, 10, 10).unwrap_err().contains("line 5"));
    }

    #[test]
    fn apertures_are_sampled_inside_their_shape_with_the_right_area() {
        let mut rng = crate::IndependentSampler::new(3);
        for (shape, area) in [
            (Aperture::Circle, std::f32::consts::PI),
            (Aperture::Square, 4.0),
            (Aperture::Polygon { sides: 6, rotation: 0.0 }, 1.5 * 3f32.sqrt()),
            (Aperture::Polygon { sides: 5, rotation: 0.3 }, 2.5 * (TAU / 5.0).sin()),
        ] {
            assert!((shape.area() - area).abs() < 1e-5, "{shape:?}");
            // Monte Carlo area: fraction of a [-1,1]² grid covered, vs the samples' spread.
            rng.start_pixel_sample(1, 1);
            let mut inside_half = 0;
            let n = 20_000;
            for _ in 0..n {
                let p = shape.sample(rng.get_2d());
                assert!(p.abs().max_element() <= 1.0 + 1e-5, "{shape:?}: {p}");
                if p.length() < 0.5 {
                    inside_half += 1;
                }
            }
            // Uniform by area: the disk of radius ½ (inside every shape here) gets π/4 / area.
            let f = f64::from(inside_half) / f64::from(n);
            let want = f64::from(std::f32::consts::PI / 4.0 / area);
            assert!((f - want).abs() < 0.015, "{shape:?}: {f} vs {want}");
        }
        assert!(Aperture::parse("polygon:2").is_err() && Aperture::parse("triangle").is_err());
        assert_eq!(
            Aperture::parse("polygon:6:30").unwrap(),
            Aperture::Polygon { sides: 6, rotation: 30f32.to_radians() }
        );
    }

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
