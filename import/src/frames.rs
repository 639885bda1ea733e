//! Frames: where an OpenSim frame path (`/bodyset/femur_r`,
//! `femur_r_offset`, `/jointset/knee_r/tibia_r_offset`, `../tibia_r`) is,
//! as a body and a fixed placement in it.
//!
//! A `PhysicalOffsetFrame` sits in its parent frame at `translation`,
//! rotated by `orientation`, a body-fixed X-Y-Z sequence (OpenSim's
//! `OffsetFrame`, `Rotation::setRotationToBodyFixedXYZ`):
//! `R = Rx(o₀)·Ry(o₁)·Rz(o₂)` — which is hilc's `orient xyz`. Chains of
//! offset frames compose.

use crate::osim::{FrameOwner, OffsetFrame, OsimModel, Vec3};

pub type Mat3 = [[f64; 3]; 3];

/// A frame fixed in a body: a point x of the frame is `translation + R x`
/// in the body.
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    pub rotation: Mat3,
    pub translation: Vec3,
    /// The body-fixed X-Y-Z angles of `rotation` (as written in the model
    /// when the placement is one offset frame).
    pub angles: Vec3,
}

const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

pub fn apply(r: &Mat3, v: Vec3) -> Vec3 {
    [0, 1, 2].map(|i| (0..3).map(|k| r[i][k] * v[k]).sum())
}

/// `Rx(a)·Ry(b)·Rz(c)`.
pub fn body_fixed_xyz(o: Vec3) -> Mat3 {
    let (sa, ca) = o[0].sin_cos();
    let (sb, cb) = o[1].sin_cos();
    let (sc, cc) = o[2].sin_cos();
    let rx = [[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]];
    let ry = [[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]];
    let rz = [[cc, -sc, 0.0], [sc, cc, 0.0], [0.0, 0.0, 1.0]];
    mul(&mul(&rx, &ry), &rz)
}

/// The angles (a, b, c) with `Rx(a)·Ry(b)·Rz(c) = r`; at gimbal lock
/// (b = ±90°) c is taken as 0.
pub fn angles_of(r: &Mat3) -> Vec3 {
    let b = r[0][2].clamp(-1.0, 1.0).asin();
    if r[0][2].abs() < 1.0 - 1e-12 {
        [(-r[1][2]).atan2(r[2][2]), b, (-r[0][1]).atan2(r[0][0])]
    } else {
        [r[2][1].atan2(r[1][1]), b, 0.0]
    }
}

impl Placement {
    pub fn identity() -> Placement {
        Placement {
            rotation: IDENTITY,
            translation: [0.0; 3],
            angles: [0.0; 3],
        }
    }

    pub fn of_offset(frame: &OffsetFrame) -> Placement {
        Placement {
            rotation: body_fixed_xyz(frame.orientation),
            translation: frame.translation,
            angles: frame.orientation,
        }
    }

    /// `self ∘ inner`: `inner` is a placement in the frame `self` places.
    pub fn then(&self, inner: &Placement) -> Placement {
        if *self == Placement::identity() {
            return inner.clone();
        }
        if *inner == Placement::identity() {
            return self.clone();
        }
        let rotation = mul(&self.rotation, &inner.rotation);
        let moved = apply(&self.rotation, inner.translation);
        Placement {
            angles: angles_of(&rotation),
            rotation,
            translation: [0, 1, 2].map(|i| self.translation[i] + moved[i]),
        }
    }

    /// A point of the frame, in the body.
    pub fn point(&self, p: Vec3) -> Vec3 {
        let r = apply(&self.rotation, p);
        [0, 1, 2].map(|i| self.translation[i] + r[i])
    }

    pub fn is_identity(&self) -> bool {
        self.translation == [0.0; 3] && self.rotation == IDENTITY
    }

    pub fn has_rotation(&self) -> bool {
        self.rotation != IDENTITY
    }
}

/// A resolved frame: the body it is fixed in (`ground` for the ground) and
/// where.
#[derive(Clone, Debug, PartialEq)]
pub struct Located {
    pub body: String,
    pub placement: Placement,
}

/// Resolves `path`, written inside joint `joint` (whose own frames a bare
/// name may refer to), or `Err` with why not.
pub fn resolve(model: &OsimModel, path: &str, joint: Option<&str>) -> Result<Located, String> {
    resolve_depth(model, path, joint, 0)
}

fn resolve_depth(
    model: &OsimModel,
    path: &str,
    joint: Option<&str>,
    depth: usize,
) -> Result<Located, String> {
    if depth > 32 {
        return Err(format!("the frames up from `{path}` form a cycle"));
    }
    let segments: Vec<&str> = path
        .split('/')
        .filter(|s| !s.is_empty() && *s != ".." && *s != ".")
        .collect();
    let Some(&last) = segments.last() else {
        return Err("the frame path is empty".to_string());
    };
    let body = |name: &str| Located {
        body: name.to_string(),
        placement: Placement::identity(),
    };
    let frame_in = |owner: &FrameOwner, name: &str| {
        model
            .frames
            .iter()
            .find(|f| f.owner == *owner && f.name == name)
    };
    let offset = |f: &OffsetFrame| -> Result<Located, String> {
        let in_joint = match &f.owner {
            FrameOwner::Joint(j) => Some(j.as_str()),
            _ => None,
        };
        let parent = resolve_depth(model, &f.parent, in_joint, depth + 1)?;
        Ok(Located {
            body: parent.body,
            placement: parent.placement.then(&Placement::of_offset(f)),
        })
    };
    // Explicit paths: /jointset/J/F, /bodyset/B[/F], /ground[/F].
    if let Some(i) = segments.iter().position(|s| *s == "jointset")
        && let (Some(j), Some(f)) = (segments.get(i + 1), segments.get(i + 2))
    {
        return match frame_in(&FrameOwner::Joint((*j).to_string()), f) {
            Some(frame) => offset(frame),
            None => Err(format!("joint `{j}` has no frame `{f}`")),
        };
    }
    if let Some(i) = segments.iter().position(|s| *s == "bodyset") {
        let Some(b) = segments.get(i + 1) else {
            return Err(format!("`{path}` names no body"));
        };
        if model.body(b).is_none() {
            return Err(format!("there is no body `{b}`"));
        }
        return match segments.get(i + 2) {
            None => Ok(body(b)),
            Some(f) => match frame_in(&FrameOwner::Body((*b).to_string()), f) {
                Some(frame) => offset(frame),
                None => Err(format!("body `{b}` has no frame `{f}`")),
            },
        };
    }
    if segments.len() == 2 && segments[0] == "ground" {
        return match frame_in(&FrameOwner::Body("ground".into()), last) {
            Some(frame) => offset(frame),
            None => Err(format!("the ground has no frame `{last}`")),
        };
    }
    // A bare or relative name: the joint's own frames, a body, the ground,
    // then any frame of that name if there is just one.
    if let Some(j) = joint
        && let Some(frame) = frame_in(&FrameOwner::Joint(j.to_string()), last)
    {
        return offset(frame);
    }
    if model.body(last).is_some() {
        return Ok(body(last));
    }
    if last == "ground" {
        return Ok(body("ground"));
    }
    let mut named = model.frames.iter().filter(|f| f.name == last);
    match (named.next(), named.next()) {
        (Some(frame), None) => offset(frame),
        (Some(_), Some(_)) => Err(format!(
            "several frames are named `{last}`; give its full path"
        )),
        (None, _) => Err(format!("there is no frame or body `{last}`")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn body_fixed_angles_round_trip() {
        for o in [[0.1, -0.4, 2.0], [-1.2, 0.3, 0.0], [0.0, 0.0, -3.0]] {
            let back = angles_of(&body_fixed_xyz(o));
            for i in 0..3 {
                assert!((back[i] - o[i]).abs() < 1e-12, "{o:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn rotations_apply_about_the_moving_axes() {
        // Rx(90°)·Ry(90°) x = Rx(90°) (−z) = y: Ry turns about the y axis
        // Rx has already moved.
        let r = body_fixed_xyz([
            std::f64::consts::FRAC_PI_2,
            std::f64::consts::FRAC_PI_2,
            0.0,
        ]);
        let x = apply(&r, [1.0, 0.0, 0.0]);
        assert!((x[0]).abs() < 1e-15 && (x[1] - 1.0).abs() < 1e-15 && x[2].abs() < 1e-15);
    }

    #[test]
    fn placements_compose() {
        let a = Placement {
            rotation: body_fixed_xyz([0.0, 0.0, std::f64::consts::FRAC_PI_2]),
            translation: [1.0, 0.0, 0.0],
            angles: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
        };
        let b = Placement {
            rotation: IDENTITY,
            translation: [1.0, 0.0, 0.0],
            angles: [0.0; 3],
        };
        let p = a.then(&b).point([0.0, 0.0, 0.0]);
        assert!((p[0] - 1.0).abs() < 1e-15 && (p[1] - 1.0).abs() < 1e-15);
    }
}
