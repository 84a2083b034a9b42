//! The k chains of a model: one tree for forward kinematics of every link, and one serial chain
//! from the root to the TCP for the Jacobian and IK.
//!
//! k keeps joint positions inside its nodes (behind mutexes), so every query first writes the
//! configuration it is asked about; [`super::RobotModel`] serialises queries with a mutex of its own
//! so two callers never interleave those writes.

use k::nalgebra as kna;
use nalgebra::{DMatrix, Isometry3};

use super::convert_k::{isometry_from_k, isometry_to_k, matrix_from_k, vector_to_k};
use super::error::KinematicsError;
use super::urdf::{JointKind, UrdfTree};

/// k's view of one model.
#[derive(Debug)]
pub(crate) struct KinChains {
    /// Every joint of the URDF plus a fixed node for the root link.
    tree: k::Chain<f64>,
    /// Root → TCP.
    arm: k::SerialChain<f64>,
    /// For each movable node of `tree`, in k's order, the index into the full configuration.
    tree_config_index: Vec<usize>,
    /// For each node of `tree`, in k's iteration order, the link whose frame it carries.
    link_of_node: Vec<usize>,
    /// Scratch space for the tree's joint positions.
    scratch: Vec<f64>,
}

fn joint_type(kind: JointKind, axis: &nalgebra::Unit<nalgebra::Vector3<f64>>) -> k::JointType<f64> {
    let axis = kna::Unit::new_normalize(vector_to_k(axis));
    match kind {
        JointKind::Revolute | JointKind::Continuous => k::JointType::Rotational { axis },
        JointKind::Prismatic => k::JointType::Linear { axis },
        JointKind::Fixed => k::JointType::Fixed,
    }
}

impl KinChains {
    /// Builds the chains of `tree`. `config_index[j]` is the full-configuration index of movable
    /// joint `j`; `tcp_link` ends the serial chain.
    pub(crate) fn build(
        tree: &UrdfTree,
        config_index: &[Option<usize>],
        tcp_link: usize,
    ) -> Result<Self, KinematicsError> {
        let root_node: k::Node<f64> = k::NodeBuilder::new()
            .name(&format!("{} (root)", tree.links[tree.root].name))
            .joint_type(k::JointType::Fixed)
            .into_node();
        let joint_nodes: Vec<k::Node<f64>> = tree
            .joints
            .iter()
            .map(|j| {
                let limits = match j.kind {
                    JointKind::Revolute | JointKind::Prismatic => {
                        j.limits.map(|l| k::joint::Range::new(l.lower, l.upper))
                    }
                    JointKind::Continuous | JointKind::Fixed => None,
                };
                k::NodeBuilder::new()
                    .name(&j.name)
                    .joint_type(joint_type(j.kind, &j.axis))
                    .origin(isometry_to_k(&j.origin))
                    .limits(limits)
                    .into_node()
            })
            .collect();
        let node_of_link = |link: usize| match tree.links[link].parent_joint {
            Some(j) => &joint_nodes[j],
            None => &root_node,
        };
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); tree.links.len()];
        for (j, joint) in tree.joints.iter().enumerate() {
            joint_nodes[j].set_parent(node_of_link(joint.parent));
            children[joint.parent].push(j);
        }
        let tcp_node = node_of_link(tcp_link).clone();
        // The node list in k's own order (depth first, parents before children, children in the
        // order they were attached), built here: k's `Chain::from_root` copies its whole queue at
        // every step, which is quadratic for a link with many children.
        let mut nodes = Vec::with_capacity(tree.links.len());
        let mut link_of_node = Vec::with_capacity(tree.links.len());
        // k's movable nodes are the list's movable nodes in list order; so are these joints.
        let mut tree_config_index = Vec::with_capacity(tree.joints.len());
        let mut stack = vec![tree.root];
        while let Some(link) = stack.pop() {
            nodes.push(node_of_link(link).clone());
            link_of_node.push(link);
            if let Some(j) = tree.links[link].parent_joint
                && tree.joints[j].kind.is_movable()
            {
                let index = config_index[j].ok_or_else(|| {
                    KinematicsError::invalid(
                        &tree.source,
                        format!("joint `{}`", tree.joints[j].name),
                        "is movable but has no configuration index",
                    )
                })?;
                tree_config_index.push(index);
            }
            for &j in children[link].iter().rev() {
                stack.push(tree.joints[j].child);
            }
        }
        let tree_chain = k::Chain::from_nodes(nodes);
        if tree_chain.dof() != tree_config_index.len() {
            return Err(KinematicsError::invalid(
                &tree.source,
                "robot",
                format!(
                    "k counts {} movable joints, the URDF {}",
                    tree_chain.dof(),
                    tree_config_index.len()
                ),
            ));
        }
        let scratch = vec![0.0; tree_config_index.len()];
        Ok(Self {
            tree: tree_chain,
            arm: k::SerialChain::from_end(&tcp_node),
            tree_config_index,
            link_of_node,
            scratch,
        })
    }

    /// Writes the pose of every link for configuration `full_q` into `out` (indexed by link).
    /// The caller has checked the length and finiteness of `full_q`.
    pub(crate) fn link_poses(&mut self, full_q: &[f64], out: &mut [Isometry3<f64>]) {
        for (slot, &i) in self.scratch.iter_mut().zip(&self.tree_config_index) {
            *slot = full_q[i];
        }
        // Unchecked: FK is asked about configurations outside the limits too (e.g. the zero pose
        // of the Panda, whose joint 4 limit excludes 0); the guard judges limits itself.
        self.tree.set_joint_positions_unchecked(&self.scratch);
        let transforms = self.tree.update_transforms();
        for (t, &link) in transforms.iter().zip(&self.link_of_node) {
            out[link] = isometry_from_k(t);
        }
    }

    /// The TCP pose for arm configuration `arm_q` (checked by the caller).
    pub(crate) fn tcp_pose(&mut self, arm_q: &[f64]) -> Isometry3<f64> {
        self.arm.set_joint_positions_unchecked(arm_q);
        isometry_from_k(&self.arm.end_transform())
    }

    /// The 6 × dof geometric Jacobian of the TCP in the base frame (rows: linear velocity, then
    /// angular velocity).
    pub(crate) fn jacobian(&mut self, arm_q: &[f64]) -> DMatrix<f64> {
        self.arm.set_joint_positions_unchecked(arm_q);
        matrix_from_k(&k::jacobian(&self.arm))
    }

    /// The serial chain, for the IK solver.
    pub(crate) fn arm(&self) -> &k::SerialChain<f64> {
        &self.arm
    }
}
