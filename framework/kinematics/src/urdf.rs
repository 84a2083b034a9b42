//! Reading a URDF (urdf-rs) into the validated link/joint tree that [`super::RobotModel`] is built
//! from.
//!
//! urdf-rs checks the XML and the tags; this module checks what it does not: that the joints form a
//! single tree, that joint types and limits are usable, and that collision geometry is made of
//! primitives (meshes and `package://` paths are refused with the link named, since this framework
//! loads no mesh files).

use std::collections::HashMap;

use nalgebra::{Isometry3, Unit, Vector3};

use super::error::KinematicsError;
use super::shapes::{CollisionShape, Primitive, pose_from_xyz_rpy};
use super::xml_check::{check_size, check_text};

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JointKind {
    /// Rotation about the axis within position limits.
    Revolute,
    /// Rotation about the axis without position limits.
    Continuous,
    /// Translation along the axis within position limits.
    Prismatic,
    /// No motion.
    Fixed,
}

impl JointKind {
    /// Whether the joint has a position variable.
    pub fn is_movable(self) -> bool {
        !matches!(self, JointKind::Fixed)
    }

    /// The URDF name of the type.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
        }
    }
}

/// Limits of a movable joint (the URDF `<limit>`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest position, rad or m (`-inf` for continuous joints).
    pub lower: f64,
    /// Highest position, rad or m (`+inf` for continuous joints).
    pub upper: f64,
    /// Largest speed, rad/s or m/s (`+inf` when the URDF gives none).
    pub velocity: f64,
    /// Largest effort, N·m or N (`+inf` when the URDF gives none).
    pub effort: f64,
}

impl JointLimits {
    /// Whether `q` lies within `[lower, upper]`.
    pub fn contains(&self, q: f64) -> bool {
        q >= self.lower && q <= self.upper
    }

    /// `q` clamped into `[lower, upper]`.
    pub fn clamp(&self, q: f64) -> f64 {
        q.clamp(self.lower, self.upper)
    }
}

/// One joint of the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct JointInfo {
    /// The URDF name.
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// Index of the parent link in [`UrdfTree::links`].
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// Pose of the joint frame in the parent link frame at position zero.
    pub origin: Isometry3<f64>,
    /// Unit axis of motion in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Limits (`None` for fixed joints).
    pub limits: Option<JointLimits>,
}

/// One link of the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkInfo {
    /// The URDF name.
    pub name: String,
    /// Index of the joint whose child this link is (`None` for the root link).
    pub parent_joint: Option<usize>,
    /// The link's collision solids in the link frame.
    pub collisions: Vec<CollisionShape>,
    /// Number of `<visual>` elements (primitives only; kept for `skil robot`).
    pub visual_count: usize,
    /// Mass from `<inertial>`, kg (0 when absent).
    pub mass: f64,
    /// RGB in [0, 1] of the first `<visual>` whose `<material>` has a colour (given inline or
    /// by the name of a `<robot>`-level material); `None` when no visual has one.
    pub colour: Option<[f64; 3]>,
}

/// A validated URDF: links and joints as one tree, root first.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfTree {
    /// The `<robot name>`.
    pub name: String,
    /// Where the text came from: a file path or `<string>`.
    pub source: String,
    /// Links in URDF order.
    pub links: Vec<LinkInfo>,
    /// Joints in URDF order.
    pub joints: Vec<JointInfo>,
    /// Index of the root link (the only link that is no joint's child).
    pub root: usize,
}

impl UrdfTree {
    /// Reads and validates the URDF file at `path`.
    pub fn from_file(path: &std::path::Path) -> Result<Self, KinematicsError> {
        let source = path.display().to_string();
        let io = |e: std::io::Error| KinematicsError::Io {
            source_name: source.clone(),
            message: e.to_string(),
        };
        // The size is checked before reading so an oversized file is never loaded into memory.
        check_size(std::fs::metadata(path).map_err(io)?.len(), &source)?;
        let text = std::fs::read_to_string(path).map_err(io)?;
        Self::from_str(&text, &source)
    }

    /// Reads and validates URDF `text`; `source` names it in errors (a path, or `<string>`).
    ///
    /// Text over [`super::MAX_URDF_BYTES`], or with more than [`super::MAX_URDF_LINKS`] links or
    /// [`super::MAX_URDF_JOINTS`] joints, is refused before parsing; XML that is not well-formed
    /// is refused with the line and column of the fault.
    pub fn from_str(text: &str, source: &str) -> Result<Self, KinematicsError> {
        check_text(text, source)?;
        // urdf-rs's reader runs xacro on files ending in .xacro; reading the text ourselves and
        // using `read_from_string` keeps loading free of external commands.
        let robot = urdf_rs::read_from_string(text).map_err(|e| KinematicsError::Parse {
            source_name: source.to_owned(),
            message: e.to_string(),
        })?;
        build_tree(&robot, source)
    }

    /// Index of the link called `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of the joint called `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Joints from the root down to `link` (root-most first).
    pub fn joints_to(&self, link: usize) -> Vec<usize> {
        let mut path = Vec::new();
        let mut current = link;
        while let Some(j) = self.links[current].parent_joint {
            path.push(j);
            current = self.joints[j].parent;
        }
        path.reverse();
        path
    }

    /// Whether `ancestor` lies on the path from the root to `link` (a link is its own ancestor).
    pub fn is_ancestor(&self, ancestor: usize, link: usize) -> bool {
        let mut current = link;
        loop {
            if current == ancestor {
                return true;
            }
            match self.links[current].parent_joint {
                Some(j) => current = self.joints[j].parent,
                None => return false,
            }
        }
    }
}

fn finite3(v: [f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn convert_geometry(
    geometry: &urdf_rs::Geometry,
    source: &str,
    what: &str,
) -> Result<Primitive, KinematicsError> {
    let primitive = match geometry {
        urdf_rs::Geometry::Box { size } => Primitive::Box { size: size.0 },
        urdf_rs::Geometry::Sphere { radius } => Primitive::Sphere { radius: *radius },
        urdf_rs::Geometry::Cylinder { radius, length } => Primitive::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Primitive::Capsule {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Mesh { filename, .. } => {
            let hint = if filename.starts_with("package://") {
                " (`package://` paths need a ROS package index, which this framework does not use)"
            } else {
                ""
            };
            return Err(KinematicsError::invalid(
                source,
                what,
                format!(
                    "uses mesh `{filename}`{hint}; only box, cylinder, sphere and capsule geometry is \
                     supported: replace the mesh with primitives that bound it"
                ),
            ));
        }
    };
    primitive
        .validate()
        .map_err(|m| KinematicsError::invalid(source, what, m))?;
    Ok(primitive)
}

/// The colour of a material, looked up by name among the robot's materials when not inline.
fn material_colour(material: &urdf_rs::Material, named: &[urdf_rs::Material]) -> Option<[f64; 3]> {
    let color = material.color.as_ref().or_else(|| {
        named
            .iter()
            .find(|m| m.name == material.name)
            .and_then(|m| m.color.as_ref())
    })?;
    let [r, g, b, _] = color.rgba.0;
    let rgb = [r, g, b];
    rgb.iter()
        .all(|c| c.is_finite())
        .then(|| rgb.map(|c| c.clamp(0.0, 1.0)))
}

fn convert_link(
    link: &urdf_rs::Link,
    materials: &[urdf_rs::Material],
    source: &str,
) -> Result<LinkInfo, KinematicsError> {
    let what = format!("link `{}`", link.name);
    let mut collisions = Vec::with_capacity(link.collision.len());
    for (i, c) in link.collision.iter().enumerate() {
        let elem = format!("{what} <collision> #{}", i + 1);
        if !finite3(c.origin.xyz.0) || !finite3(c.origin.rpy.0) {
            return Err(KinematicsError::invalid(
                source,
                elem,
                "origin is not finite",
            ));
        }
        collisions.push(CollisionShape {
            primitive: convert_geometry(&c.geometry, source, &elem)?,
            origin: pose_from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0),
        });
    }
    for (i, v) in link.visual.iter().enumerate() {
        convert_geometry(&v.geometry, source, &format!("{what} <visual> #{}", i + 1))?;
    }
    let mass = link.inertial.mass.value;
    if !(mass.is_finite() && mass >= 0.0) {
        return Err(KinematicsError::invalid(
            source,
            what,
            format!("inertial mass must be ≥ 0, got {mass}"),
        ));
    }
    Ok(LinkInfo {
        name: link.name.clone(),
        parent_joint: None,
        collisions,
        visual_count: link.visual.len(),
        mass,
        colour: link
            .visual
            .iter()
            .filter_map(|v| v.material.as_ref())
            .find_map(|m| material_colour(m, materials)),
    })
}

fn convert_joint(
    joint: &urdf_rs::Joint,
    link_index: &HashMap<&str, usize>,
    source: &str,
) -> Result<JointInfo, KinematicsError> {
    let what = format!("joint `{}`", joint.name);
    let kind = match joint.joint_type {
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        ref other => {
            return Err(KinematicsError::invalid(
                source,
                what,
                format!(
                    "type {other:?} is not supported (use revolute, continuous, prismatic or fixed)"
                ),
            ));
        }
    };
    let find = |name: &str, role: &str| {
        link_index.get(name).copied().ok_or_else(|| {
            KinematicsError::invalid(
                source,
                &what,
                format!("{role} link `{name}` does not exist"),
            )
        })
    };
    let parent = find(&joint.parent.link, "parent")?;
    let child = find(&joint.child.link, "child")?;
    if parent == child {
        return Err(KinematicsError::invalid(
            source,
            what,
            format!("parent and child are the same link `{}`", joint.parent.link),
        ));
    }
    if !finite3(joint.origin.xyz.0) || !finite3(joint.origin.rpy.0) {
        return Err(KinematicsError::invalid(
            source,
            what,
            "origin is not finite",
        ));
    }
    let axis_vec = Vector3::from(joint.axis.xyz.0);
    let axis = match kind {
        JointKind::Fixed => Vector3::z_axis(),
        _ => Unit::try_new(axis_vec, 1e-9)
            .filter(|_| axis_vec.iter().all(|x| x.is_finite()))
            .ok_or_else(|| {
                KinematicsError::invalid(
                    source,
                    &what,
                    format!("axis {:?} is not a usable direction", joint.axis.xyz.0),
                )
            })?,
    };
    let l = &joint.limit;
    let velocity = if l.velocity > 0.0 {
        l.velocity
    } else {
        f64::INFINITY
    };
    let effort = if l.effort > 0.0 {
        l.effort
    } else {
        f64::INFINITY
    };
    let limits = match kind {
        JointKind::Fixed => None,
        JointKind::Continuous => Some(JointLimits {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity,
            effort,
        }),
        JointKind::Revolute | JointKind::Prismatic => {
            if !(l.lower.is_finite() && l.upper.is_finite() && l.lower < l.upper) {
                return Err(KinematicsError::invalid(
                    source,
                    what,
                    format!(
                        "a {} joint needs <limit lower upper> with lower < upper, got [{}, {}]",
                        kind.as_str(),
                        l.lower,
                        l.upper
                    ),
                ));
            }
            if l.velocity.is_nan() || l.velocity < 0.0 {
                return Err(KinematicsError::invalid(
                    source,
                    what,
                    format!("velocity limit must be ≥ 0, got {}", l.velocity),
                ));
            }
            Some(JointLimits {
                lower: l.lower,
                upper: l.upper,
                velocity,
                effort,
            })
        }
    };
    Ok(JointInfo {
        name: joint.name.clone(),
        kind,
        parent,
        child,
        origin: pose_from_xyz_rpy(joint.origin.xyz.0, joint.origin.rpy.0),
        axis,
        limits,
    })
}

/// Validates a parsed URDF into a tree (`pub(super)` so the scaling test can time it alone).
pub(super) fn build_tree(
    robot: &urdf_rs::Robot,
    source: &str,
) -> Result<UrdfTree, KinematicsError> {
    if robot.links.is_empty() {
        return Err(KinematicsError::invalid(source, "robot", "has no links"));
    }
    let mut links = Vec::with_capacity(robot.links.len());
    let mut link_index: HashMap<&str, usize> = HashMap::new();
    for (i, link) in robot.links.iter().enumerate() {
        if link_index.insert(link.name.as_str(), i).is_some() {
            return Err(KinematicsError::invalid(
                source,
                format!("link `{}`", link.name),
                "is defined twice",
            ));
        }
        links.push(convert_link(link, &robot.materials, source)?);
    }
    let mut joints = Vec::with_capacity(robot.joints.len());
    let mut joint_names: HashMap<&str, usize> = HashMap::new();
    for (i, joint) in robot.joints.iter().enumerate() {
        if joint_names.insert(joint.name.as_str(), i).is_some() {
            return Err(KinematicsError::invalid(
                source,
                format!("joint `{}`", joint.name),
                "is defined twice",
            ));
        }
        let info = convert_joint(joint, &link_index, source)?;
        let child = &mut links[info.child];
        if let Some(other) = child.parent_joint {
            return Err(KinematicsError::invalid(
                source,
                format!("link `{}`", child.name),
                format!(
                    "is the child of two joints, `{}` and `{}` (a URDF must be a tree)",
                    robot.joints[other].name, joint.name
                ),
            ));
        }
        child.parent_joint = Some(i);
        joints.push(info);
    }
    let roots: Vec<usize> = (0..links.len())
        .filter(|&i| links[i].parent_joint.is_none())
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(KinematicsError::invalid(
                source,
                "robot",
                "every link is some joint's child, so the joints form a loop",
            ));
        }
        many => {
            let names: Vec<&str> = many.iter().map(|&i| links[i].name.as_str()).collect();
            return Err(KinematicsError::invalid(
                source,
                "robot",
                format!(
                    "has {} root links ({}); connect them with joints into one tree",
                    many.len(),
                    names.join(", ")
                ),
            ));
        }
    };
    // With one parent per link and a single root, the links reached from the root by following
    // children are exactly those not on a loop; one walk over the tree finds them (a walk up from
    // every link would take time quadratic in the depth of a long chain).
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
    for j in &joints {
        children[j.parent].push(j.child);
    }
    let mut reached = vec![false; links.len()];
    let mut stack = vec![root];
    reached[root] = true;
    while let Some(link) = stack.pop() {
        for &c in &children[link] {
            if !reached[c] {
                reached[c] = true;
                stack.push(c);
            }
        }
    }
    if let Some(i) = reached.iter().position(|r| !r) {
        return Err(KinematicsError::invalid(
            source,
            format!("link `{}`", links[i].name),
            "lies on a loop of joints",
        ));
    }
    Ok(UrdfTree {
        name: robot.name.clone(),
        source: source.to_owned(),
        links,
        joints,
        root,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn urdf(body: &str) -> String {
        format!(r#"<?xml version="1.0"?><robot name="t">{body}</robot>"#)
    }

    const TWO_LINKS: &str = r#"
        <link name="a"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
        <link name="b"/>
        <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
          <axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="2" effort="5"/></joint>"#;

    fn err(body: &str) -> String {
        UrdfTree::from_str(&urdf(body), "test.urdf")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn reads_a_valid_tree() {
        let t = UrdfTree::from_str(&urdf(TWO_LINKS), "test.urdf").unwrap();
        assert_eq!(t.root, 0);
        assert_eq!(t.joints[0].kind, JointKind::Revolute);
        assert_eq!(t.links[0].collisions.len(), 1);
        assert_eq!(t.joints_to(1), vec![0]);
    }

    #[test]
    fn link_colours_come_from_inline_or_named_materials() {
        let t = UrdfTree::from_str(
            &urdf(
                r#"<material name="skin"><color rgba="0.9 0.7 0.5 1"/></material>
                <link name="a"><visual><geometry><box size="1 1 1"/></geometry><material name="skin"/></visual></link>
                <link name="b"><visual><geometry><box size="1 1 1"/></geometry><material name="x"><color rgba="0.1 0.2 1.5 1"/></material></visual></link>
                <link name="c"><visual><geometry><box size="1 1 1"/></geometry><material name="unknown"/></visual></link>
                <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
                <joint name="ac" type="fixed"><parent link="a"/><child link="c"/></joint>"#,
            ),
            "test.urdf",
        )
        .unwrap();
        let colour = |name: &str| t.links[t.link_index(name).unwrap()].colour;
        assert_eq!(colour("a"), Some([0.9, 0.7, 0.5]));
        // Clamped into [0, 1].
        assert_eq!(colour("b"), Some([0.1, 0.2, 1.0]));
        assert_eq!(colour("c"), None);
    }

    #[test]
    fn mesh_and_package_paths_are_refused_with_the_link() {
        let e = err(
            r#"<link name="a"><collision><geometry><mesh filename="package://x/a.stl"/></geometry></collision></link>"#,
        );
        assert!(e.contains("test.urdf"), "{e}");
        assert!(e.contains("link `a` <collision> #1"), "{e}");
        assert!(e.contains("package://"), "{e}");
        let e = err(
            r#"<link name="a"><visual><geometry><mesh filename="a.dae"/></geometry></visual></link>"#,
        );
        assert!(
            e.contains("link `a` <visual> #1") && e.contains("a.dae"),
            "{e}"
        );
    }

    #[test]
    fn unsupported_joint_type_is_named() {
        let e = err(r#"<link name="a"/><link name="b"/>
            <joint name="float" type="floating"><parent link="a"/><child link="b"/></joint>"#);
        assert!(e.contains("joint `float`") && e.contains("Floating"), "{e}");
        // A type urdf-rs does not know at all is a parse error, not a panic.
        let e = err(r#"<link name="a"/><link name="b"/>
            <joint name="j" type="screw"><parent link="a"/><child link="b"/></joint>"#);
        assert!(e.contains("malformed"), "{e}");
    }

    #[test]
    fn missing_parent_loop_and_forest_are_errors() {
        let e = err(r#"<link name="a"/><link name="b"/>
            <joint name="j" type="fixed"><parent link="nope"/><child link="b"/></joint>"#);
        assert!(
            e.contains("joint `j`: parent link `nope` does not exist"),
            "{e}"
        );
        let e = err(r#"<link name="a"/><link name="b"/>
            <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
            <joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint>"#);
        assert!(e.contains("loop"), "{e}");
        let e = err(r#"<link name="r"/><link name="a"/><link name="b"/>
            <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
            <joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint>"#);
        assert!(e.contains("loop"), "{e}");
        let e = err(r#"<link name="a"/><link name="b"/>"#);
        assert!(e.contains("2 root links (a, b)"), "{e}");
        let e = err(r#"<link name="a"/><link name="b"/><link name="c"/>
            <joint name="j1" type="fixed"><parent link="a"/><child link="c"/></joint>
            <joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>"#);
        assert!(e.contains("child of two joints, `j1` and `j2`"), "{e}");
    }

    #[test]
    fn bad_limits_axis_and_syntax_are_errors() {
        let e = err(r#"<link name="a"/><link name="b"/>
            <joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>"#);
        assert!(
            e.contains("joint `j`") && e.contains("lower < upper"),
            "{e}"
        );
        let e = err(r#"<link name="a"/><link name="b"/>
            <joint name="j" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/>
            <limit lower="0" upper="1" velocity="1"/></joint>"#);
        assert!(e.contains("axis"), "{e}");
        let e = err(
            r#"<link name="a"><collision><geometry><sphere radius="-1"/></geometry></collision></link>"#,
        );
        assert!(e.contains("radius must be a positive number"), "{e}");
        let e = UrdfTree::from_str("<robot name='x'><link name='a'>", "broken.urdf")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("URDF broken.urdf is malformed"), "{e}");
        let e = UrdfTree::from_str("", "empty.urdf")
            .unwrap_err()
            .to_string();
        assert!(e.contains("empty.urdf"), "{e}");
    }

    #[test]
    fn missing_file_names_the_path() {
        let e = UrdfTree::from_file(std::path::Path::new("/nonexistent/robot.urdf"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/robot.urdf"), "{e}");
    }
}
