//! The camera rig: where the camera is (static, keyed, or on a Bézier path), where it looks
//! (a possibly animated target, or keyed orientations), its field of view, and an optional
//! parent node.

use glam::{DMat4, DQuat, DVec3};

use super::track::{Extrapolation, RotationTrack, Track};
use crate::math::bezier::{self, Composite};

/// How the camera moves along its path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathSpeed {
    /// Constant speed: equal times cover equal arc lengths.
    Constant,
    /// Arc length follows a CSS `cubic-bezier` easing of normalised time.
    Eased([f64; 4]),
    /// The raw curve parameter (speed varies with the control points).
    Parameter,
}

#[derive(Debug, Clone)]
pub struct CameraPath {
    pub curve: Composite,
    /// Seconds at which the camera is at the start and at the end of the curve.
    pub start: f64,
    pub end: f64,
    pub speed: PathSpeed,
    pub extrapolation: Extrapolation,
}

impl CameraPath {
    pub fn position(&self, t: f64) -> DVec3 {
        let tau = (self.extrapolation.wrap(t, self.start, self.end) - self.start) / (self.end - self.start);
        match self.speed {
            PathSpeed::Parameter => self.curve.point(tau * self.curve.len_segments() as f64),
            PathSpeed::Constant => self.curve.point(self.curve.u_at_length(tau * self.curve.total_length())),
            PathSpeed::Eased(p) => {
                self.curve.point(self.curve.u_at_length(bezier::css_ease(p, tau) * self.curve.total_length()))
            }
        }
    }
}

#[derive(Debug, Clone)]
pub enum Position {
    Static(DVec3),
    Keyed(Track<DVec3>),
    Path(CameraPath),
}

#[derive(Debug, Clone)]
pub enum Aim {
    /// Look at a point (static or keyed), with an up vector.
    LookAt(Position),
    /// Keyed orientations (camera looks down its local -Z).
    Orientation(RotationTrack),
    /// A fixed orientation.
    Fixed(DQuat),
}

#[derive(Debug, Clone)]
pub struct CameraRig {
    pub parent: Option<usize>,
    pub position: Position,
    pub aim: Aim,
    pub up: DVec3,
    pub vfov_deg: f64,
    pub vfov_track: Option<Track<f64>>,
    /// The field of view from a keyed focal length and film height (USD cameras: both
    /// interpolate linearly, the angle follows, `2·atan(h / 2f)`); takes precedence.
    pub film: Option<(Track<f64>, Track<f64>)>,
    pub lens: LensRig,
    /// An orthographic camera's film height in scene units (keyed where `ortho_track` is
    /// given); `None`: perspective.
    pub ortho_height: Option<f64>,
    pub ortho_track: Option<Track<f64>>,
    /// Lens shift in fractions of the frame's larger side (`model::Camera::shift`).
    pub shift: [f64; 2],
}

/// A thin lens (depth of field): aperture radius 0 is a pinhole.
#[derive(Debug, Clone, Default)]
pub struct LensRig {
    /// Radius of the lens disk (or of the circle around the aperture polygon), scene units.
    pub aperture_radius: f64,
    pub aperture_track: Option<Track<f64>>,
    /// Distance of the plane in focus along the view direction, scene units.
    pub focus_distance: f64,
    pub focus_track: Option<Track<f64>>,
    /// Aperture blades: 0 a round aperture, 3 or more a regular polygon.
    pub blades: u32,
    /// Rotation of the polygon, degrees.
    pub blade_rotation_deg: f64,
}

impl Default for CameraRig {
    fn default() -> Self {
        CameraRig {
            parent: None,
            position: Position::Static(DVec3::new(0.0, 0.0, 5.0)),
            aim: Aim::LookAt(Position::Static(DVec3::ZERO)),
            up: DVec3::Y,
            vfov_deg: 40.0,
            vfov_track: None,
            film: None,
            lens: LensRig::default(),
            ortho_height: None,
            ortho_track: None,
            shift: [0.0, 0.0],
        }
    }
}

/// The camera at one time.
#[derive(Debug, Clone, Copy)]
pub struct CameraState {
    /// Rigid; looks down local -Z, +Y up.
    pub camera_to_world: DMat4,
    pub vfov_deg: f64,
    /// The lens at this time (aperture radius 0: a pinhole).
    pub aperture_radius: f64,
    pub focus_distance: f64,
    pub blades: u32,
    pub blade_rotation_deg: f64,
    /// An orthographic camera's film height at this time (`None`: perspective).
    pub ortho_height: Option<f64>,
    /// Lens shift in fractions of the frame's larger side.
    pub shift: [f64; 2],
}

impl CameraState {
    pub fn position(&self) -> DVec3 {
        self.camera_to_world.w_axis.truncate()
    }
    pub fn forward(&self) -> DVec3 {
        -self.camera_to_world.z_axis.truncate().normalize()
    }
    pub fn up(&self) -> DVec3 {
        self.camera_to_world.y_axis.truncate().normalize()
    }
}

fn sample(p: &Position, t: f64) -> DVec3 {
    match p {
        Position::Static(v) => *v,
        Position::Keyed(k) => k.sample(t),
        Position::Path(path) => path.position(t),
    }
}

/// Camera-to-world rotation looking from `eye` at `target`. Falls back to the previous
/// convention-free choice (looking down -Z) if the target coincides with the eye, and picks
/// another up vector when up is parallel to the view direction, so no frame yields NaN.
pub fn look_at(eye: DVec3, target: DVec3, up: DVec3) -> DQuat {
    let f = (target - eye).normalize_or_zero();
    if f == DVec3::ZERO {
        return DQuat::IDENTITY;
    }
    let mut r = f.cross(up);
    if r.length_squared() < 1e-20 {
        r = f.cross(if f.x.abs() < 0.9 { DVec3::X } else { DVec3::Z });
    }
    let r = r.normalize();
    let u = r.cross(f);
    DQuat::from_mat3(&glam::DMat3::from_cols(r, u, -f))
}

impl CameraRig {
    pub fn is_static(&self) -> bool {
        let pos_static = matches!(self.position, Position::Static(_));
        let aim_static = matches!(self.aim, Aim::LookAt(Position::Static(_)) | Aim::Fixed(_));
        pos_static
            && aim_static
            && self.vfov_track.is_none()
            && self.film.as_ref().is_none_or(|(f, h)| f.keys().len() == 1 && h.keys().len() == 1)
            && self.parent.is_none()
            && self.lens.aperture_track.is_none()
            && self.lens.focus_track.is_none()
            && self.ortho_track.is_none()
    }

    /// Evaluates the rig; `node_world` are the nodes' world transforms at the same time.
    pub fn evaluate(&self, t: f64, node_world: &[DMat4]) -> CameraState {
        let eye = sample(&self.position, t);
        let rot = match &self.aim {
            Aim::LookAt(target) => look_at(eye, sample(target, t), self.up),
            Aim::Orientation(track) => track.sample(t),
            Aim::Fixed(q) => *q,
        };
        let local = DMat4::from_rotation_translation(rot, eye);
        let camera_to_world = match self.parent {
            Some(p) => {
                // Keep the camera rigid under a scaled parent.
                let (_, r, tr) = (node_world[p] * local).to_scale_rotation_translation();
                DMat4::from_rotation_translation(r.normalize(), tr)
            }
            None => local,
        };
        let vfov_deg = match &self.film {
            Some((focal, height)) => 2.0 * (height.sample(t) / (2.0 * focal.sample(t))).atan().to_degrees(),
            None => self.vfov_track.as_ref().map_or(self.vfov_deg, |k| k.sample(t)),
        }
        .clamp(1e-3, 179.0);
        let lens = &self.lens;
        let aperture_radius = lens.aperture_track.as_ref().map_or(lens.aperture_radius, |k| k.sample(t)).max(0.0);
        let focus_distance = lens.focus_track.as_ref().map_or(lens.focus_distance, |k| k.sample(t)).max(1e-6);
        CameraState {
            camera_to_world,
            vfov_deg,
            aperture_radius,
            focus_distance,
            blades: lens.blades,
            blade_rotation_deg: lens.blade_rotation_deg,
            ortho_height: self.ortho_height.map(|h| self.ortho_track.as_ref().map_or(h, |k| k.sample(t)).max(1e-9)),
            shift: self.shift,
        }
    }
}
