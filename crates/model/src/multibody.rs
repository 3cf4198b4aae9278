//! Rigid multibody kinematics and dynamics for the robot's kinematic tree: forward kinematics,
//! frame Jacobians (Eq. 2), the joint-space mass matrix by the composite-rigid-body algorithm
//! (CRBA) and inverse dynamics / bias forces by the recursive Newton–Euler algorithm (RNEA),
//! as Eq. 4 needs (`M`, `h`). Derivation and conventions in `docs/arm-dynamics.md`.
//!
//! Written by hand on nalgebra because no pure-Rust dynamics crate is trustworthy here (the
//! `featherstone` crate's velocity terms disagree with Pinocchio by up to 21 N·m); this one is
//! tested against Pinocchio (`tests/data/pinocchio_reference.json`).
//!
//! All spatial quantities are expressed in the world frame at the world origin, in Plücker
//! order `[angular; linear]`. This keeps CRBA free of frame transforms. Revolute and prismatic joints
//! are modelled (the robot has no others); fixed joints are merged into their parent body.
//!
//! The per-call functions write into a preallocated [`MultibodyData`] and do not allocate.

use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix3, Matrix6, Rotation3, Translation3, Unit, UnitQuaternion,
    Vector3, Vector6,
};

use crate::error::FieldError;

/// Kind of a movable joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, q in rad.
    Revolute,
    /// Translation along the axis, q in m (used for the ball's rolling translation in the
    /// simulator; the robot's URDF itself has none).
    Prismatic,
}

/// A body of the tree: the moving side of one joint, with every link rigidly attached to it
/// merged in.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Name of the joint that moves this body.
    pub joint_name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Name of the URDF link the joint moves.
    pub link_name: String,
    /// Index of the parent body, `None` for the fixed base.
    pub parent: Option<usize>,
    /// Pose of the joint frame at q = 0 in the parent body's frame.
    pub placement: Isometry3<f64>,
    /// Joint axis in the joint frame (unit).
    pub axis: Unit<Vector3<f64>>,
    /// Mass of the body and of all links merged into it, kg.
    pub mass_kg: f64,
    /// Centre of mass in the body frame, m.
    pub com_m: Vector3<f64>,
    /// Rotational inertia about the CoM in the body frame, kg·m².
    pub inertia_com_kg_m2: Matrix3<f64>,
    /// Lower joint limit, rad (−∞ for a continuous joint).
    pub lower_rad: f64,
    /// Upper joint limit, rad (+∞ for a continuous joint).
    pub upper_rad: f64,
    /// Effort limit, N·m.
    pub effort_limit_n_m: f64,
    /// Velocity limit, rad/s.
    pub velocity_limit_rad_s: f64,
}

/// A named frame fixed to a body (or to the base).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Frame name (the URDF link name).
    pub name: String,
    /// The body it is attached to, `None` for the fixed base.
    pub body: Option<usize>,
    /// Its pose in that body's frame.
    pub placement: Isometry3<f64>,
}

/// A fixed-base kinematic tree of revolute joints. Bodies are in topological order (every
/// parent before its children), so index = position in q, v and τ.
#[derive(Debug, Clone, PartialEq)]
pub struct MultibodyModel {
    bodies: Vec<Body>,
    frames: Vec<Frame>,
    gravity_m_s2: Vector3<f64>,
}

/// Workspace of the algorithms, allocated once per model by [`MultibodyModel::data`].
#[derive(Debug, Clone)]
pub struct MultibodyData {
    /// World pose of every body frame (after [`MultibodyModel::forward_kinematics`]).
    pub body_pose: Vec<Isometry3<f64>>,
    /// Motion subspace of every joint in world Plücker coordinates at the origin.
    pub motion_subspace: Vec<Vector6<f64>>,
    /// Spatial inertia of every body, world frame at the origin.
    pub spatial_inertia: Vec<Matrix6<f64>>,
    velocity: Vec<Vector6<f64>>,
    acceleration: Vec<Vector6<f64>>,
    force: Vec<Vector6<f64>>,
    composite: Vec<Matrix6<f64>>,
    /// Joint-space mass matrix (after [`MultibodyModel::crba`]).
    pub mass_matrix: DMatrix<f64>,
    /// Joint torques (after [`MultibodyModel::rnea`] or [`MultibodyModel::bias_forces`]).
    pub tau: DVector<f64>,
}

/// Wrong vector length handed to an algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("expected a vector of {expected} joint values, got {got}")]
pub struct DimensionError {
    /// The model's number of joints.
    pub expected: usize,
    /// The length received.
    pub got: usize,
}

/// Skew-symmetric cross-product matrix `[a]×`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

fn ang(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}
fn lin(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[3], v[4], v[5])
}
fn stack(a: &Vector3<f64>, l: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, l.x, l.y, l.z)
}

/// Spatial motion cross product `V ×ₘ M`.
fn cross_motion(v: &Vector6<f64>, m: &Vector6<f64>) -> Vector6<f64> {
    let (w, vo) = (ang(v), lin(v));
    let (mw, mv) = (ang(m), lin(m));
    stack(&w.cross(&mw), &(w.cross(&mv) + vo.cross(&mw)))
}

/// Spatial force cross product `V ×* F`.
fn cross_force(v: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let (w, vo) = (ang(v), lin(v));
    let (n, fl) = (ang(f), lin(f));
    stack(&(w.cross(&n) + vo.cross(&fl)), &w.cross(&fl))
}

/// Spatial inertia at the world origin of a body of mass `m`, CoM `c` (world) and
/// rotational inertia `ic` about the CoM (world axes):
/// `[[I_c + m[c]×[c]×ᵀ, m[c]×], [m[c]×ᵀ, m·1]]`.
pub fn spatial_inertia_at_origin(m: f64, c: &Vector3<f64>, ic: &Matrix3<f64>) -> Matrix6<f64> {
    let cx = skew(c);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(ic + m * cx * cx.transpose()));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(m * cx));
    out.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(m * cx.transpose()));
    out.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(m * Matrix3::identity()));
    out
}

/// Mass, CoM and rotational inertia about the CoM of a set of rigid bodies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// Total mass, kg.
    pub mass_kg: f64,
    /// Centre of mass, m (in whatever frame the parts were given).
    pub com_m: Vector3<f64>,
    /// Inertia about the CoM, kg·m² (same frame).
    pub inertia_com_kg_m2: Matrix3<f64>,
}

impl MassProperties {
    /// Nothing.
    pub fn zero() -> Self {
        Self {
            mass_kg: 0.0,
            com_m: Vector3::zeros(),
            inertia_com_kg_m2: Matrix3::zeros(),
        }
    }

    /// Combines two parts (parallel-axis theorem).
    pub fn combine(&self, other: &MassProperties) -> MassProperties {
        let m = self.mass_kg + other.mass_kg;
        if m <= 0.0 {
            return Self::zero();
        }
        let c = (self.mass_kg * self.com_m + other.mass_kg * other.com_m) / m;
        let shift = |p: &MassProperties| {
            let d = p.com_m - c;
            p.inertia_com_kg_m2
                + p.mass_kg * (d.norm_squared() * Matrix3::identity() - d * d.transpose())
        };
        MassProperties {
            mass_kg: m,
            com_m: c,
            inertia_com_kg_m2: shift(self) + shift(other),
        }
    }

    /// The same body seen from a frame in which its own frame has pose `pose`.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> MassProperties {
        let r = pose.rotation.to_rotation_matrix();
        MassProperties {
            mass_kg: self.mass_kg,
            com_m: (pose * nalgebra::Point3::from(self.com_m)).coords,
            inertia_com_kg_m2: r.matrix() * self.inertia_com_kg_m2 * r.matrix().transpose(),
        }
    }
}

/// Validates a rigid body's inertial data: mass ≥ 0 (> 0 if any inertia is given), inertia
/// symmetric positive definite and satisfying the triangle inequalities of its principal moments.
pub fn validate_inertia(
    field: &str,
    mass_kg: f64,
    inertia: &Matrix3<f64>,
) -> Result<(), FieldError> {
    if !mass_kg.is_finite() || inertia.iter().any(|v| !v.is_finite()) {
        return Err(FieldError::new(
            field,
            "mass and inertia must be finite (found NaN or ∞)",
        ));
    }
    if mass_kg < 0.0 {
        return Err(FieldError::new(
            field,
            format!("mass must be > 0, got {mass_kg}"),
        ));
    }
    if mass_kg == 0.0 {
        if inertia.iter().any(|v| *v != 0.0) {
            return Err(FieldError::new(
                field,
                "mass is 0 but the inertia is not: a link with inertia must have a mass > 0",
            ));
        }
        return Ok(());
    }
    let eig = nalgebra::SymmetricEigen::new(*inertia).eigenvalues;
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    if a <= 0.0 || b <= 0.0 || c <= 0.0 {
        return Err(FieldError::new(
            field,
            format!(
                "inertia is not positive definite (principal moments {a:.4e}, {b:.4e}, {c:.4e} kg·m²)"
            ),
        ));
    }
    let tol = 1e-9 * (a + b + c);
    if a + b + tol < c || a + c + tol < b || b + c + tol < a {
        return Err(FieldError::new(
            field,
            format!(
                "principal moments {a:.4e}, {b:.4e}, {c:.4e} violate the triangle inequality: no real body has them"
            ),
        ));
    }
    Ok(())
}

fn pose_to_isometry(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let t = Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]);
    let r = UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]);
    Isometry3::from_parts(t, r)
}

fn urdf_inertia(i: &urdf_rs::Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    )
}

impl MultibodyModel {
    /// Builds the tree from a parsed URDF. Joints named in `locked` are treated as fixed at the
    /// given angle (rad), as Pinocchio's `buildReducedModel` does. Errors name the link/joint.
    pub fn from_urdf(
        robot: &urdf_rs::Robot,
        locked: &[(&str, f64)],
        gravity_m_s2: Vector3<f64>,
    ) -> Result<Self, FieldError> {
        let is_child = |name: &str| robot.joints.iter().any(|j| j.child.link == name);
        let roots: Vec<&urdf_rs::Link> =
            robot.links.iter().filter(|l| !is_child(&l.name)).collect();
        let root = match roots.as_slice() {
            [one] => *one,
            [] => {
                return Err(FieldError::new(
                    "robot",
                    "no root link (every link is a joint's child)",
                ));
            }
            many => {
                let names: Vec<&str> = many.iter().map(|l| l.name.as_str()).collect();
                return Err(FieldError::new(
                    "robot",
                    format!("more than one root link: {names:?}"),
                ));
            }
        };
        for (name, _) in locked {
            if !robot.joints.iter().any(|j| j.name == *name) {
                return Err(FieldError::new(
                    format!("joint[{name}]"),
                    "locked joint not in the URDF",
                ));
            }
        }
        let mut model = MultibodyModel {
            bodies: Vec::new(),
            frames: Vec::new(),
            gravity_m_s2,
        };
        // Depth-first over links: (link, body it is welded to, pose of the link in that body).
        let mut stack: Vec<(&str, Option<usize>, Isometry3<f64>)> =
            vec![(root.name.as_str(), None, Isometry3::identity())];
        let mut visited = 0usize;
        while let Some((link_name, body, pose)) = stack.pop() {
            visited += 1;
            if visited > robot.links.len() {
                return Err(FieldError::new(
                    "robot",
                    "the joints do not form a tree (a link is reached twice)",
                ));
            }
            let link = robot
                .links
                .iter()
                .find(|l| l.name == link_name)
                .ok_or_else(|| {
                    FieldError::new(
                        format!("link[{link_name}]"),
                        "named by a joint but not defined",
                    )
                })?;
            let inertia = urdf_inertia(&link.inertial.inertia);
            let mass = link.inertial.mass.value;
            validate_inertia(&format!("link[{link_name}].inertial"), mass, &inertia)?;
            let origin = pose_to_isometry(&link.inertial.origin);
            if origin.translation.vector.iter().any(|v| !v.is_finite()) {
                return Err(FieldError::new(
                    format!("link[{link_name}].inertial.origin"),
                    "must be finite",
                ));
            }
            if let Some(b) = body {
                // CoM: pose ∘ inertial origin; inertia rotated by pose ∘ inertial rotation.
                let com_in_body = (pose * nalgebra::Point3::from(origin.translation.vector)).coords;
                let r = (pose.rotation * origin.rotation).to_rotation_matrix();
                let part = MassProperties {
                    mass_kg: mass,
                    com_m: com_in_body,
                    inertia_com_kg_m2: r.matrix() * inertia * r.matrix().transpose(),
                };
                let bd = &mut model.bodies[b];
                let merged = MassProperties {
                    mass_kg: bd.mass_kg,
                    com_m: bd.com_m,
                    inertia_com_kg_m2: bd.inertia_com_kg_m2,
                }
                .combine(&part);
                bd.mass_kg = merged.mass_kg;
                bd.com_m = merged.com_m;
                bd.inertia_com_kg_m2 = merged.inertia_com_kg_m2;
            }
            model.frames.push(Frame {
                name: link_name.to_string(),
                body,
                placement: pose,
            });
            // children in reverse file order so that the stack pops them in file order
            for joint in robot
                .joints
                .iter()
                .rev()
                .filter(|j| j.parent.link == link_name)
            {
                let field = format!("joint[{}]", joint.name);
                let jo = pose_to_isometry(&joint.origin);
                if jo
                    .translation
                    .vector
                    .iter()
                    .chain(joint.origin.rpy.iter())
                    .any(|v| !v.is_finite())
                {
                    return Err(FieldError::new(format!("{field}.origin"), "must be finite"));
                }
                let x = pose * jo;
                let axis = Vector3::new(joint.axis.xyz[0], joint.axis.xyz[1], joint.axis.xyz[2]);
                let locked_at = locked
                    .iter()
                    .find(|(n, _)| *n == joint.name)
                    .map(|(_, v)| *v);
                match joint.joint_type {
                    urdf_rs::JointType::Fixed => stack.push((joint.child.link.as_str(), body, x)),
                    urdf_rs::JointType::Revolute
                    | urdf_rs::JointType::Continuous
                    | urdf_rs::JointType::Prismatic => {
                        let axis = Unit::try_new(axis, 1e-9)
                            .filter(|_| axis.iter().all(|v| v.is_finite()))
                            .ok_or_else(|| {
                                FieldError::new(
                                    format!("{field}.axis"),
                                    "must be a finite non-zero vector",
                                )
                            })?;
                        let kind = if joint.joint_type == urdf_rs::JointType::Prismatic {
                            JointKind::Prismatic
                        } else {
                            JointKind::Revolute
                        };
                        if let Some(angle) = locked_at {
                            let locked_motion = match kind {
                                JointKind::Revolute => Isometry3::from_parts(
                                    Translation3::identity(),
                                    UnitQuaternion::from_axis_angle(&axis, angle),
                                ),
                                JointKind::Prismatic => Isometry3::from_parts(
                                    Translation3::from(axis.into_inner() * angle),
                                    UnitQuaternion::identity(),
                                ),
                            };
                            stack.push((joint.child.link.as_str(), body, x * locked_motion));
                            continue;
                        }
                        let continuous = joint.joint_type == urdf_rs::JointType::Continuous;
                        let l = &joint.limit;
                        let (lower, upper) = if continuous {
                            (f64::NEG_INFINITY, f64::INFINITY)
                        } else {
                            if !(l.lower.is_finite() && l.upper.is_finite() && l.lower < l.upper) {
                                return Err(FieldError::new(
                                    format!("{field}.limit"),
                                    format!(
                                        "needs finite lower < upper, got [{}, {}]",
                                        l.lower, l.upper
                                    ),
                                ));
                            }
                            (l.lower, l.upper)
                        };
                        if !(l.effort.is_finite() && l.effort > 0.0) {
                            return Err(FieldError::new(
                                format!("{field}.limit.effort"),
                                format!("must be finite and > 0, got {}", l.effort),
                            ));
                        }
                        if !(l.velocity.is_finite() && l.velocity > 0.0) {
                            return Err(FieldError::new(
                                format!("{field}.limit.velocity"),
                                format!("must be finite and > 0, got {}", l.velocity),
                            ));
                        }
                        model.bodies.push(Body {
                            joint_name: joint.name.clone(),
                            kind,
                            link_name: joint.child.link.clone(),
                            parent: body,
                            placement: x,
                            axis,
                            mass_kg: 0.0,
                            com_m: Vector3::zeros(),
                            inertia_com_kg_m2: Matrix3::zeros(),
                            lower_rad: lower,
                            upper_rad: upper,
                            effort_limit_n_m: l.effort,
                            velocity_limit_rad_s: l.velocity,
                        });
                        stack.push((
                            joint.child.link.as_str(),
                            Some(model.bodies.len() - 1),
                            Isometry3::identity(),
                        ));
                    }
                    ref other => {
                        return Err(FieldError::new(
                            format!("{field}.type"),
                            format!(
                                "{other:?} joints are not supported (only revolute, continuous, prismatic, fixed)"
                            ),
                        ));
                    }
                }
            }
        }
        if visited != robot.links.len() {
            return Err(FieldError::new(
                "robot",
                "some links are not connected to the root",
            ));
        }
        Ok(model)
    }

    /// Number of joints (= length of q, v, τ).
    pub fn nv(&self) -> usize {
        self.bodies.len()
    }

    /// The bodies, in joint order.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// The named frames.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// Gravity vector in the world frame, m/s².
    pub fn gravity_m_s2(&self) -> Vector3<f64> {
        self.gravity_m_s2
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.joint_name == name)
    }

    /// Index of a frame by name.
    pub fn frame_index(&self, name: &str) -> Option<usize> {
        self.frames.iter().position(|f| f.name == name)
    }

    /// Allocates the workspace for this model (once; the algorithms then do not allocate).
    pub fn data(&self) -> MultibodyData {
        let n = self.nv();
        MultibodyData {
            body_pose: vec![Isometry3::identity(); n],
            motion_subspace: vec![Vector6::zeros(); n],
            spatial_inertia: vec![Matrix6::zeros(); n],
            velocity: vec![Vector6::zeros(); n],
            acceleration: vec![Vector6::zeros(); n],
            force: vec![Vector6::zeros(); n],
            composite: vec![Matrix6::zeros(); n],
            mass_matrix: DMatrix::zeros(n, n),
            tau: DVector::zeros(n),
        }
    }

    fn check(&self, v: &[f64]) -> Result<(), DimensionError> {
        if v.len() == self.nv() {
            Ok(())
        } else {
            Err(DimensionError {
                expected: self.nv(),
                got: v.len(),
            })
        }
    }

    /// Forward kinematics: body poses, world motion subspaces and spatial inertias.
    pub fn forward_kinematics(
        &self,
        data: &mut MultibodyData,
        q: &[f64],
    ) -> Result<(), DimensionError> {
        self.check(q)?;
        for (i, b) in self.bodies.iter().enumerate() {
            let parent = b
                .parent
                .map_or(Isometry3::identity(), |p| data.body_pose[p]);
            let joint = match b.kind {
                JointKind::Revolute => Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&b.axis, q[i]),
                ),
                JointKind::Prismatic => Isometry3::from_parts(
                    Translation3::from(b.axis.into_inner() * q[i]),
                    UnitQuaternion::identity(),
                ),
            };
            let pose = parent * b.placement * joint;
            data.body_pose[i] = pose;
            let axis_w = pose.rotation * b.axis.into_inner();
            let point_w = pose.translation.vector;
            data.motion_subspace[i] = match b.kind {
                JointKind::Revolute => stack(&axis_w, &point_w.cross(&axis_w)),
                JointKind::Prismatic => stack(&Vector3::zeros(), &axis_w),
            };
            let r: Rotation3<f64> = pose.rotation.to_rotation_matrix();
            let com_w = pose * nalgebra::Point3::from(b.com_m);
            let ic_w = r.matrix() * b.inertia_com_kg_m2 * r.matrix().transpose();
            data.spatial_inertia[i] = spatial_inertia_at_origin(b.mass_kg, &com_w.coords, &ic_w);
        }
        Ok(())
    }

    /// Inverse dynamics τ = M(q)q̈ + h(q, q̇) by RNEA; result in `data.tau`. Also runs the
    /// forward kinematics.
    pub fn rnea(
        &self,
        data: &mut MultibodyData,
        q: &[f64],
        v: &[f64],
        a: &[f64],
    ) -> Result<(), DimensionError> {
        self.rnea_on_accelerating_base(data, q, v, a, &Vector3::zeros())
    }

    /// [`Self::rnea`] with the base translating with linear acceleration
    /// `base_acceleration_m_s2` (world axes, m/s²), as
    /// [`Self::bias_forces_on_accelerating_base`]: `τ = M(q) q̈ + h(q, q̇; a_base − g)`.
    pub fn rnea_on_accelerating_base(
        &self,
        data: &mut MultibodyData,
        q: &[f64],
        v: &[f64],
        a: &[f64],
        base_acceleration_m_s2: &Vector3<f64>,
    ) -> Result<(), DimensionError> {
        self.check(v)?;
        self.check(a)?;
        self.forward_kinematics(data, q)?;
        // gravity as a fictitious base acceleration
        let base_acc = stack(
            &Vector3::zeros(),
            &(base_acceleration_m_s2 - self.gravity_m_s2),
        );
        for (i, b) in self.bodies.iter().enumerate() {
            let (vp, ap) = b.parent.map_or((Vector6::zeros(), base_acc), |p| {
                (data.velocity[p], data.acceleration[p])
            });
            let s = data.motion_subspace[i];
            let vi = vp + s * v[i];
            let ai = ap + s * a[i] + cross_motion(&vi, &(s * v[i]));
            let inertia = data.spatial_inertia[i];
            data.velocity[i] = vi;
            data.acceleration[i] = ai;
            data.force[i] = inertia * ai + cross_force(&vi, &(inertia * vi));
        }
        for i in (0..self.nv()).rev() {
            data.tau[i] = data.motion_subspace[i].dot(&data.force[i]);
            if let Some(p) = self.bodies[i].parent {
                let f = data.force[i];
                data.force[p] += f;
            }
        }
        Ok(())
    }

    /// Bias forces h(q, q̇) = Coriolis + centrifugal + gravity (RNEA with q̈ = 0); in `data.tau`.
    pub fn bias_forces(
        &self,
        data: &mut MultibodyData,
        q: &[f64],
        v: &[f64],
    ) -> Result<(), DimensionError> {
        self.bias_forces_on_accelerating_base(data, q, v, &Vector3::zeros())
    }

    /// Bias forces with the base (the model's world frame) translating with linear
    /// acceleration `base_acceleration_m_s2` (world axes, m/s², e.g. the ball centre of a
    /// ballbot whose model is rooted there): RNEA with q̈ = 0 and the base acceleration
    /// `a_base − g` in place of `−g` (a translating frame adds the inertial load `−m a_base` to
    /// every body, exactly like gravity). A uniform base velocity has no effect (Galilean), so
    /// none is needed. In `data.tau`.
    pub fn bias_forces_on_accelerating_base(
        &self,
        data: &mut MultibodyData,
        q: &[f64],
        v: &[f64],
        base_acceleration_m_s2: &Vector3<f64>,
    ) -> Result<(), DimensionError> {
        self.check(v)?;
        self.forward_kinematics(data, q)?;
        let base_acc = stack(
            &Vector3::zeros(),
            &(base_acceleration_m_s2 - self.gravity_m_s2),
        );
        for (i, b) in self.bodies.iter().enumerate() {
            let (vp, ap) = b.parent.map_or((Vector6::zeros(), base_acc), |p| {
                (data.velocity[p], data.acceleration[p])
            });
            let s = data.motion_subspace[i];
            let vi = vp + s * v[i];
            let ai = ap + cross_motion(&vi, &(s * v[i]));
            let inertia = data.spatial_inertia[i];
            data.velocity[i] = vi;
            data.acceleration[i] = ai;
            data.force[i] = inertia * ai + cross_force(&vi, &(inertia * vi));
        }
        for i in (0..self.nv()).rev() {
            data.tau[i] = data.motion_subspace[i].dot(&data.force[i]);
            if let Some(p) = self.bodies[i].parent {
                let f = data.force[i];
                data.force[p] += f;
            }
        }
        Ok(())
    }

    /// Joint-space mass matrix M(q) by CRBA; result in `data.mass_matrix`. Uses the motion
    /// subspaces and inertias of the last forward kinematics (call that, or `rnea`, first).
    pub fn crba(&self, data: &mut MultibodyData) {
        let n = self.nv();
        for i in 0..n {
            data.composite[i] = data.spatial_inertia[i];
        }
        for i in (0..n).rev() {
            if let Some(p) = self.bodies[i].parent {
                let c = data.composite[i];
                data.composite[p] += c;
            }
        }
        for i in 0..n {
            let f = data.composite[i] * data.motion_subspace[i];
            data.mass_matrix[(i, i)] = data.motion_subspace[i].dot(&f);
            let mut j = self.bodies[i].parent;
            while let Some(jj) = j {
                let mij = data.motion_subspace[jj].dot(&f);
                data.mass_matrix[(i, jj)] = mij;
                data.mass_matrix[(jj, i)] = mij;
                j = self.bodies[jj].parent;
            }
        }
        // entries between bodies on different branches are zero
        for i in 0..n {
            for j in 0..i {
                if !self.is_ancestor(j, i) {
                    data.mass_matrix[(i, j)] = 0.0;
                    data.mass_matrix[(j, i)] = 0.0;
                }
            }
        }
    }

    /// Whether body `a` is an ancestor of (or is) body `b`.
    pub fn is_ancestor(&self, a: usize, b: usize) -> bool {
        let mut k = Some(b);
        while let Some(kk) = k {
            if kk == a {
                return true;
            }
            k = self.bodies[kk].parent;
        }
        false
    }

    /// World pose of a frame after forward kinematics.
    pub fn frame_pose(&self, data: &MultibodyData, frame: usize) -> Isometry3<f64> {
        let f = &self.frames[frame];
        f.body.map_or(Isometry3::identity(), |b| data.body_pose[b]) * f.placement
    }

    /// Geometric Jacobian of a frame, rows `[linear; angular]`, linear velocity of the frame
    /// origin and angular velocity both in world axes (Pinocchio's LOCAL_WORLD_ALIGNED), into
    /// `out` (6 × nv). Uses the last forward kinematics.
    pub fn frame_jacobian(
        &self,
        data: &MultibodyData,
        frame: usize,
        out: &mut nalgebra::Matrix6xX<f64>,
    ) {
        out.fill(0.0);
        let p = self.frame_pose(data, frame).translation.vector;
        let mut k = self.frames[frame].body;
        while let Some(j) = k {
            let s = data.motion_subspace[j];
            let w = ang(&s);
            let v = lin(&s) + w.cross(&p);
            out.fixed_view_mut::<3, 1>(0, j).copy_from(&v);
            out.fixed_view_mut::<3, 1>(3, j).copy_from(&w);
            k = self.bodies[j].parent;
        }
    }

    /// Mass properties of the bodies for which `include(i)` holds, in the world frame.
    pub fn mass_properties(
        &self,
        data: &MultibodyData,
        include: impl Fn(usize) -> bool,
    ) -> MassProperties {
        let mut total = MassProperties::zero();
        for (i, b) in self.bodies.iter().enumerate() {
            if include(i) && b.mass_kg > 0.0 {
                let part = MassProperties {
                    mass_kg: b.mass_kg,
                    com_m: b.com_m,
                    inertia_com_kg_m2: b.inertia_com_kg_m2,
                }
                .transformed(&data.body_pose[i]);
                total = total.combine(&part);
            }
        }
        total
    }
}

/// ZYX Euler angles `[α_z, α_y, α_x]` of a rotation `R = R_z(α_z) R_y(α_y) R_x(α_x)` (the task
/// orientation coordinates of Eq. 1).
pub fn euler_zyx(r: &Rotation3<f64>) -> Vector3<f64> {
    let m = r.matrix();
    let ay = (-m[(2, 0)]).clamp(-1.0, 1.0).asin();
    let az = m[(1, 0)].atan2(m[(0, 0)]);
    let ax = m[(2, 1)].atan2(m[(2, 2)]);
    Vector3::new(az, ay, ax)
}

/// The map `E` with `ω = E(α) α̇` for ZYX Euler angles `α = [α_z, α_y, α_x]`.
pub fn euler_zyx_rate_matrix(euler: &Vector3<f64>) -> Matrix3<f64> {
    let (sz, cz) = euler[0].sin_cos();
    let (sy, cy) = euler[1].sin_cos();
    Matrix3::new(0.0, -sz, cz * cy, 0.0, cz, sz * cy, 1.0, 0.0, -sy)
}

/// Analytic task Jacobian of Eq. 2, `∂[p; α_zyx]/∂q` (6 × nv), from the geometric Jacobian
/// `[J_v; J_ω]`: rows 3–5 become `E(α)⁻¹ J_ω`. `None` at the Euler singularity |cos α_y| < 1e-6.
pub fn analytic_jacobian(
    geometric: &nalgebra::Matrix6xX<f64>,
    euler: &Vector3<f64>,
    out: &mut nalgebra::Matrix6xX<f64>,
) -> Option<()> {
    if euler[1].cos().abs() < 1e-6 {
        return None;
    }
    let e_inv = euler_zyx_rate_matrix(euler).try_inverse()?;
    for j in 0..geometric.ncols() {
        let w = Vector3::new(geometric[(3, j)], geometric[(4, j)], geometric[(5, j)]);
        let rates = e_inv * w;
        for r in 0..3 {
            out[(r, j)] = geometric[(r, j)];
            out[(3 + r, j)] = rates[r];
        }
    }
    Some(())
}

impl MultibodyModel {
    /// `J̇ q̇` of a frame, rows `[linear; angular]` as in [`MultibodyModel::frame_jacobian`]: the
    /// classical acceleration of the frame origin (and angular acceleration) when q̈ = 0 and
    /// gravity is off. Needs the forward kinematics of the same `q`; overwrites the velocity and
    /// acceleration workspaces (call it after `bias_forces`/`rnea` if you need both).
    pub fn frame_bias_acceleration(
        &self,
        data: &mut MultibodyData,
        v: &[f64],
        frame: usize,
    ) -> Result<Vector6<f64>, DimensionError> {
        self.check(v)?;
        for (i, b) in self.bodies.iter().enumerate() {
            let (vp, ap) = b.parent.map_or((Vector6::zeros(), Vector6::zeros()), |p| {
                (data.velocity[p], data.acceleration[p])
            });
            let sv = data.motion_subspace[i] * v[i];
            let vi = vp + sv;
            data.velocity[i] = vi;
            data.acceleration[i] = ap + cross_motion(&vi, &sv);
        }
        let f = &self.frames[frame];
        let p = self.frame_pose(data, frame).translation.vector;
        let (vel, acc) = f.body.map_or((Vector6::zeros(), Vector6::zeros()), |b| {
            (data.velocity[b], data.acceleration[b])
        });
        let w = ang(&vel);
        let v_point = lin(&vel) + w.cross(&p);
        // classical acceleration of a body point = spatial acceleration at the point + ω × v
        let a_point = lin(&acc) + ang(&acc).cross(&p) + w.cross(&v_point);
        let wd = ang(&acc);
        Ok(Vector6::new(
            a_point.x, a_point.y, a_point.z, wd.x, wd.y, wd.z,
        ))
    }
}
