//! Checks of [`SafetyGuard`] on the Panda: each kind of verdict, bad input, and the sweep property
//! over 10 000 random commands in a scene with obstacles, judged by independent dense sampling.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::*;
use skil_core::types::{Command, GripperCommand, RobotState};
use skil_kinematics::fixtures::{panda, xarm_allegro};
use skil_kinematics::{IkOptions, RobotModel};

/// A comfortable Panda configuration: TCP about 0.5 m in front of the base, pointing down.
const READY: [f64; 7] = [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785];

fn state_at(model: &RobotModel, q: &[f64], width: f64) -> RobotState {
    RobotState {
        joint_positions: q.to_vec(),
        joint_velocities: vec![0.0; q.len()],
        ee_pose: model.tcp_pose(q).unwrap(),
        gripper_width: Some(width),
        hand_joints: Vec::new(),
        stamp: 0.0,
    }
}

fn command_to(q: &[f64]) -> Command {
    Command {
        joint_targets: q.to_vec(),
        hand_targets: Vec::new(),
        ee_target: None,
        gripper: None,
    }
}

fn config() -> SafetyConfig {
    SafetyConfig {
        workspace: Some(WorkspaceBox {
            min: [-1.0, -1.0, 0.0],
            max: [1.0, 1.0, 1.4],
        }),
        margin: 0.02,
        max_ee_speed: Some(1.0),
        max_joint_speed: Some(2.0),
        obstacles: Vec::new(),
        table_height: Some(0.0),
        tick_period: 0.1,
        ..SafetyConfig::default()
    }
}

/// Ten obstacles around the Panda, clear of its base column and of the poses the tests start from
/// (`READY`, TCP near (0.46, 0, 0.40), and a low pose over the table at x ≈ 0.7).
fn ten_obstacles() -> Vec<Obstacle> {
    vec![
        Obstacle::Box {
            size: [0.3, 0.3, 0.2],
            position: [0.55, 0.3, 0.1],
            rpy: [0.0; 3],
        },
        Obstacle::Box {
            size: [0.1, 0.3, 0.05],
            position: [0.5, -0.35, 0.75],
            rpy: [0.0; 3],
        },
        Obstacle::Sphere {
            radius: 0.1,
            position: [0.3, -0.45, 0.3],
        },
        Obstacle::Sphere {
            radius: 0.08,
            position: [-0.3, 0.45, 0.6],
        },
        Obstacle::Cylinder {
            radius: 0.05,
            length: 0.6,
            position: [0.75, -0.3, 0.3],
            rpy: [0.0; 3],
        },
        Obstacle::Cylinder {
            radius: 0.04,
            length: 0.5,
            position: [-0.45, -0.3, 0.5],
            rpy: [FRAC_PI_2, 0.0, 0.0],
        },
        Obstacle::Box {
            size: [0.2, 0.2, 0.4],
            position: [-0.55, 0.0, 0.2],
            rpy: [0.0; 3],
        },
        Obstacle::Sphere {
            radius: 0.06,
            position: [0.0, 0.55, 0.95],
        },
        Obstacle::Box {
            size: [0.5, 0.05, 0.3],
            position: [0.2, 0.65, 0.3],
            rpy: [0.0, 0.0, 0.3],
        },
        Obstacle::Cylinder {
            radius: 0.1,
            length: 0.1,
            position: [0.0, -0.6, 0.2],
            rpy: [0.0; 3],
        },
    ]
}

/// The Panda guard with the ten obstacles (also used by the benchmark's set-up check).
pub(crate) fn scene_guard() -> SafetyGuard {
    let cfg = SafetyConfig {
        obstacles: ten_obstacles(),
        ..config()
    };
    SafetyGuard::new(panda(), cfg).unwrap()
}

fn reject_reason(v: Verdict) -> Rejection {
    match v {
        Verdict::Reject { reason } => reason,
        other => panic!("expected a rejection, got {other:?}"),
    }
}

#[test]
fn small_motion_in_free_space_is_accepted() {
    let mut g = scene_guard();
    let m = panda();
    let s = state_at(&m, &READY, 0.04);
    let mut q = READY;
    q[0] += 0.05;
    q[3] += 0.05;
    assert_eq!(g.check(&s, &command_to(&q)), Verdict::Accept);
    // Holding still is always fine, with a consistent ee_target too.
    let hold = Command::hold(&s);
    assert_eq!(g.check(&s, &hold), Verdict::Accept);
    assert_eq!(g.stats().accepted, 2);
}

#[test]
fn malformed_commands_are_rejected_never_panic() {
    let mut g = scene_guard();
    let m = panda();
    let s = state_at(&m, &READY, 0.04);
    let mut nan = command_to(&READY);
    nan.joint_targets[2] = f64::NAN;
    let r = reject_reason(g.check(&s, &nan));
    assert_eq!(r, Rejection::NonFinite);
    assert!(r.to_string().contains("NaN"), "{r}");
    let short = command_to(&READY[..5]);
    let r = reject_reason(g.check(&s, &short));
    assert_eq!(
        r,
        Rejection::JointCount {
            got: 5,
            expected: 7
        }
    );
    assert_eq!(
        r.to_string(),
        "command has 5 joint targets, the robot has 7 joints"
    );
    let mut hand = command_to(&READY);
    hand.hand_targets = vec![0.0; 3];
    let r = reject_reason(g.check(&s, &hand));
    assert_eq!(
        r,
        Rejection::HandCount {
            got: 3,
            expected: 0
        }
    );
    assert!(r.to_string().contains("hand targets"), "{r}");
    let mut wide = command_to(&READY);
    wide.gripper = Some(GripperCommand::Width(0.5));
    let r = reject_reason(g.check(&s, &wide));
    assert!(
        matches!(r, Rejection::GripperWidth { width, .. } if width == 0.5),
        "{r:?}"
    );
    assert!(r.to_string().contains("gripper width"), "{r}");
    let mut effort = command_to(&READY);
    effort.gripper = Some(GripperCommand::Effort(3.0));
    let r = reject_reason(g.check(&s, &effort));
    assert_eq!(r, Rejection::GripperEffort(3.0));
    assert!(r.to_string().contains("effort"), "{r}");
    let mut far = READY;
    far[3] = 1.0;
    let r = reject_reason(g.check(&s, &command_to(&far)));
    assert!(
        matches!(&r, Rejection::JointLimit { joint, target, .. } if joint == "panda_joint4" && *target == 1.0),
        "{r:?}"
    );
    let text = r.to_string();
    assert!(
        text.contains("`panda_joint4`") && text.contains("outside its limits"),
        "{text}"
    );
    let mut bad_state = s.clone();
    bad_state.joint_positions.pop();
    let r = reject_reason(g.check(&bad_state, &command_to(&READY)));
    assert!(matches!(r, Rejection::State(_)), "{r:?}");
    assert!(r.to_string().contains("robot state"), "{r}");
    let mut inf_state = s.clone();
    inf_state.joint_positions[0] = f64::INFINITY;
    assert!(matches!(
        g.check(&inf_state, &command_to(&READY)),
        Verdict::Reject { .. }
    ));
    // A robot without a gripper refuses gripper commands.
    let x = xarm_allegro();
    let mut gx = SafetyGuard::new(x.clone(), config()).unwrap();
    let home = [0.0, -0.5, -1.0, 0.0, 1.5, 0.0];
    let sx = RobotState {
        joint_positions: home.to_vec(),
        joint_velocities: vec![0.0; 6],
        ee_pose: x.tcp_pose(&home).unwrap(),
        gripper_width: None,
        hand_joints: x.zero_configuration()[6..].to_vec(),
        stamp: 0.0,
    };
    let mut c = command_to(&home);
    c.gripper = Some(GripperCommand::Width(0.01));
    let r = reject_reason(gx.check(&sx, &c));
    assert!(matches!(r, Rejection::NoGripper { .. }), "{r:?}");
    assert!(r.to_string().contains("has no gripper"), "{r}");
}

#[test]
fn small_limit_excursions_are_clamped() {
    let mut g = scene_guard();
    let m = panda();
    let mut q = READY;
    q[6] = 2.89;
    let s = state_at(&m, &q, 0.04);
    let mut t = q;
    t[6] = 2.8973 + 0.01;
    let Verdict::Clamp { command, reason } = g.check(&s, &command_to(&t)) else {
        panic!("not clamped")
    };
    assert!(reason.contains("panda_joint7"), "{reason}");
    assert_eq!(command.joint_targets[6], 2.8973);
}

/// Straight-line distance the TCP moves from configuration `a` to `b`, metres.
fn tcp_travel(m: &RobotModel, a: &[f64], b: &[f64]) -> f64 {
    let p = |q: &[f64]| m.tcp_pose(q).unwrap().translation.vector;
    (p(b) - p(a)).norm()
}

#[test]
fn speed_limits_scale_the_motion() {
    let mut g = scene_guard();
    let m = panda();
    let s = state_at(&m, &READY, 0.04);
    let mut t = READY;
    t[0] += 0.5; // 5 rad/s at 10 Hz against a 2 rad/s limit
    let Verdict::Clamp { command, reason } = g.check(&s, &command_to(&t)) else {
        panic!("not clamped")
    };
    assert!(reason.contains("speed"), "{reason}");
    let dq = command.joint_targets[0] - READY[0];
    assert!(dq > 0.0 && dq <= 0.2 + 1e-12, "{dq}");
    // The TCP limit (1 m/s = 0.1 m per tick) holds for the clamped command.
    assert!(tcp_travel(&m, &READY, &command.joint_targets) <= 0.1 + 1e-9);
    // A clamped command is itself accepted.
    assert_eq!(g.check(&s, &command), Verdict::Accept);
}

#[test]
fn fitted_joints_are_not_speed_limited_but_the_tcp_is() {
    let m = panda();
    let s = state_at(&m, &READY, 0.04);
    let fitted = |max_ee_speed| {
        SafetyGuard::new(
            m.clone(),
            SafetyConfig {
                max_ee_speed,
                joints_fitted: true,
                ..config()
            },
        )
        .unwrap()
    };
    // The flange joint turns the hand about the TCP axis: the TCP stays put.
    let mut spin = READY;
    spin[6] += 0.3; // 3 rad/s against the 2 rad/s joint limit
    assert_eq!(fitted(None).check(&s, &command_to(&spin)), Verdict::Accept);
    let Verdict::Clamp { .. } = scene_guard().check(&s, &command_to(&spin)) else {
        panic!("measured joints: the same command is speed-limited")
    };
    // A large shoulder motion still meets the TCP limit (1 m/s = 0.1 m per tick).
    let mut swing = READY;
    swing[0] += 0.5;
    let Verdict::Clamp { command, reason } = fitted(Some(1.0)).check(&s, &command_to(&swing))
    else {
        panic!("not clamped")
    };
    assert!(reason.contains("TCP speed"), "{reason}");
    assert!(tcp_travel(&m, &READY, &command.joint_targets) <= 0.1 + 1e-9);
}

#[test]
fn with_fitted_joints_only_the_hand_is_checked_along_the_straight_tcp_path() {
    let m = panda();
    let s = state_at(&m, &READY, 0.04);
    let full = m.full_configuration(&READY, Some(0.04), &[]).unwrap();
    let links = m.link_poses(&full).unwrap();
    let at = |name: &str| links[m.tree().link_index(name).unwrap()].translation.vector;
    let guard = |obstacles: Vec<Obstacle>, joints_fitted| {
        SafetyGuard::new(
            m.clone(),
            SafetyConfig {
                obstacles,
                joints_fitted,
                ..config()
            },
        )
        .unwrap()
    };
    // Only the links below the last arm joint are in the fitted guard's scene.
    let names: Vec<String> = guard(Vec::new(), true)
        .world()
        .body_links()
        .iter()
        .map(|&l| m.links()[l].name.clone())
        .collect();
    assert!(
        names.iter().all(|n| n.starts_with("panda_link7")
            || n.starts_with("panda_link8")
            || n.starts_with("panda_hand")
            || n.ends_with("finger")),
        "{names:?}"
    );
    assert!(names.iter().any(|n| n == "panda_leftfinger"), "{names:?}");
    // A sphere on the fitted elbow: the measured arm is in contact, the fitted one is not known
    // there.
    let e = at("panda_link4");
    let elbow = vec![Obstacle::Sphere {
        radius: 0.03,
        position: [e.x, e.y, e.z],
    }];
    let mut small = READY;
    small[5] += 0.02;
    let r = reject_reason(guard(elbow.clone(), false).check(&s, &command_to(&small)));
    assert!(matches!(r, Rejection::InContact { .. }), "{r:?}");
    assert_eq!(
        guard(elbow, true).check(&s, &command_to(&small)),
        Verdict::Accept
    );
    // A sphere halfway along the TCP's straight path of a command: the hand would pass through
    // it although both ends are clear.
    let mut step = READY;
    step[0] += 0.3;
    let p0 = m.tcp_pose(&READY).unwrap().translation.vector;
    let p1 = m.tcp_pose(&step).unwrap().translation.vector;
    assert!(
        (p1 - p0).norm() > 0.12,
        "the TCP moves {:.3} m",
        (p1 - p0).norm()
    );
    let mid = (p0 + p1) / 2.0;
    let in_the_way = vec![Obstacle::Sphere {
        radius: 0.005,
        position: [mid.x, mid.y, mid.z],
    }];
    let mut fitted = SafetyGuard::new(
        m.clone(),
        SafetyConfig {
            obstacles: in_the_way,
            joints_fitted: true,
            margin: 0.005,
            max_ee_speed: None,
            ..config()
        },
    )
    .unwrap();
    let r = reject_reason(fitted.check(&s, &command_to(&step)));
    let Rejection::Collision { fraction, .. } = r else {
        panic!("{r:?}")
    };
    assert!(fraction > 0.0 && fraction < 1.0, "{fraction}");
}

#[test]
fn workspace_ik_table_and_self_collisions_are_rejected() {
    let m = panda();
    let s = state_at(&m, &READY, 0.04);
    // A box with the current TCP inside and the commanded one outside: its bound on the axis the
    // TCP moves most along lies halfway.
    let mut down = READY;
    down[1] += 0.1;
    let p0 = s.ee_pose.translation.vector;
    let p1 = m.tcp_pose(&down).unwrap().translation.vector;
    let d = p1 - p0;
    let axis = d.iamax();
    let mut min = [p0.x - 0.3, p0.y - 0.3, p0.z - 0.3];
    let mut max = [p0.x + 0.3, p0.y + 0.3, p0.z + 0.3];
    if d[axis] > 0.0 {
        max[axis] = p0[axis] + 0.5 * d[axis];
    } else {
        min[axis] = p0[axis] + 0.5 * d[axis];
    }
    let mut tight = SafetyGuard::new(
        m.clone(),
        SafetyConfig {
            workspace: Some(WorkspaceBox { min, max }),
            ..config()
        },
    )
    .unwrap();
    let r = reject_reason(tight.check(&s, &command_to(&down)));
    assert!(matches!(r, Rejection::Workspace { .. }), "{r:?}");
    assert!(r.to_string().contains("workspace"), "{r}");

    // IK success: an ee_target that the joint targets do not reach.
    let mut g = SafetyGuard::new(m.clone(), config()).unwrap();
    let mut c = command_to(&READY);
    c.ee_target = Some(Isometry3::translation(0.1, 0.0, 0.0) * s.ee_pose);
    let r = reject_reason(g.check(&s, &c));
    assert!(
        matches!(r, Rejection::IkFailed { position_error, .. } if (position_error - 0.1).abs() < 1e-4),
        "{r:?}"
    );
    assert!(r.to_string().contains("100.0 mm"), "{r}");

    // The table: from a pose low over the table, pushing down reaches it.
    let low = [0.0, 0.75, 0.0, -1.6, 0.0, 2.35, 0.785];
    let z_low = m.tcp_pose(&low).unwrap().translation.z;
    assert!(z_low < 0.2, "{z_low}");
    let sl = state_at(&m, &low, 0.04);
    let mut lower = low;
    lower[1] += 0.15;
    lower[3] += 0.05;
    let r = reject_reason(g.check(&sl, &command_to(&lower)));
    assert!(r.is_collision(), "{r:?}");
    assert!(r.to_string().contains("the table"), "{r}");
    // With `stop_before_collision` the same command goes down to the margin and stops there.
    let stopping = SafetyConfig {
        stop_before_collision: true,
        ..config()
    };
    let mut stop = SafetyGuard::new(m.clone(), stopping.clone()).unwrap();
    let Verdict::Clamp { command, reason } = stop.check(&sl, &command_to(&lower)) else {
        panic!("expected a clamp");
    };
    assert!(reason.contains("stopped before the margin"), "{reason}");
    let z_stop = m.tcp_pose(&command.joint_targets).unwrap().translation.z;
    assert!(z_stop < z_low - 0.005, "moved down: {z_low} → {z_stop}");
    // The stopped command is one the plain guard accepts, and the next push down is refused:
    // the robot is at the margin.
    let at = state_at(&m, &command.joint_targets, 0.04);
    assert!(matches!(g.check(&sl, &command), Verdict::Accept));
    let mut further = command.joint_targets.clone();
    further[1] += 0.05;
    assert!(reject_reason(stop.check(&at, &command_to(&further))).is_collision());
    // And a motion that leaves the workspace box stops inside it.
    let mut tight_stop = SafetyGuard::new(
        m.clone(),
        SafetyConfig {
            workspace: Some(WorkspaceBox { min, max }),
            ..stopping
        },
    )
    .unwrap();
    let Verdict::Clamp { command, .. } = tight_stop.check(&s, &command_to(&down)) else {
        panic!("expected a clamp");
    };
    let p = m
        .tcp_pose(&command.joint_targets)
        .unwrap()
        .translation
        .vector;
    assert!((0..3).all(|k| p[k] >= min[k] && p[k] <= max[k]), "{p:?}");
    assert!(
        (p - p0).norm() > 0.2 * d.norm(),
        "it moved: {p:?} from {p0:?}"
    );

    // Self collision: find a configuration where links touch (no table, no obstacles), then
    // command a small step into it from just before the first contact on the way from READY.
    let mut selfg = SafetyGuard::new(
        m.clone(),
        SafetyConfig {
            table_height: None,
            workspace: None,
            max_ee_speed: None,
            ..config()
        },
    )
    .unwrap();
    let mut probe = selfg.world().clone();
    let limits = m.arm_limits();
    let mut rng = Lcg(7);
    let touches = |probe: &mut CollisionWorld, q: &[f64]| {
        let full = m.full_configuration(q, Some(0.04), &[]).unwrap();
        probe.any_contact(&m.link_poses(&full).unwrap())
    };
    let bad = loop {
        let q: Vec<f64> = limits.iter().map(|l| rng.range(l.lower, l.upper)).collect();
        if touches(&mut probe, &q) {
            break q;
        }
    };
    let lerp = |t: f64| -> Vec<f64> {
        READY
            .iter()
            .zip(&bad)
            .map(|(a, b)| a + t * (b - a))
            .collect()
    };
    let t_contact = (0..=400)
        .map(|i| i as f64 / 400.0)
        .find(|&t| touches(&mut probe, &lerp(t)))
        .unwrap_or(1.0);
    let span = READY
        .iter()
        .zip(&bad)
        .map(|(a, b)| (b - a).abs())
        .fold(0.0, f64::max);
    let start = lerp((t_contact - 0.15 / span).max(0.0));
    let r = reject_reason(selfg.check(&state_at(&m, &start, 0.04), &command_to(&lerp(t_contact))));
    assert!(matches!(r, Rejection::Collision { .. }), "{r:?}");
    assert!(r.to_string().contains("collision: links"), "{r}");
}

#[test]
fn a_robot_resting_near_the_table_may_lift_off_but_not_press_on() {
    let m = panda();
    let mut g = SafetyGuard::new(m.clone(), config()).unwrap();
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let at = |z: f64, seed: &[f64]| {
        let target = Isometry3::from_parts(Translation3::new(0.55, 0.0, z), down);
        m.solve_ik(&target, seed, &IkOptions::default())
            .unwrap()
            .joints
    };
    // The fingertips end at the TCP: 1.2 cm above the table is inside the 2 cm margin.
    let low = at(0.012, &READY);
    let s = state_at(&m, &low, 0.04);
    let up = command_to(&at(0.03, &low));
    assert_eq!(g.check(&s, &up), Verdict::Accept);
    let r = reject_reason(g.check(&s, &command_to(&at(0.006, &low))));
    assert!(r.is_collision(), "{r:?}");
    assert!(r.to_string().contains("the table"), "{r}");
}

#[test]
fn scene_excludes_only_resting_contacts() {
    let g = scene_guard();
    let pairs = g.world().checked_pairs();
    let has = |a: &str, b: &str| {
        pairs
            .iter()
            .any(|(x, y)| (x == a && y == b) || (x == b && y == a))
    };
    // The hand can hit the base and the upper arm; fingers touch each other when closed, and
    // adjacent links always touch, so those pairs are not checked.
    assert!(has("panda_hand", "panda_link0"));
    assert!(has("panda_hand", "panda_link2"));
    assert!(!has("panda_leftfinger", "panda_rightfinger"));
    assert!(!has("panda_link3", "panda_link4"));
    let table = g.world().table_links();
    assert!(!table.contains(&"panda_link0".to_owned()));
    assert!(table.contains(&"panda_hand".to_owned()));
}

#[test]
fn bad_configs_name_the_field() {
    let m = panda();
    let bad = |c: SafetyConfig| SafetyGuard::new(m.clone(), c).unwrap_err();
    assert!(
        bad(SafetyConfig {
            margin: -1.0,
            ..config()
        })
        .contains("`margin`")
    );
    assert!(
        bad(SafetyConfig {
            tick_period: 0.0,
            ..config()
        })
        .contains("`tick_period`")
    );
    assert!(
        bad(SafetyConfig {
            max_ee_speed: Some(f64::NAN),
            ..config()
        })
        .contains("`max_ee_speed`")
    );
    let e = bad(SafetyConfig {
        workspace: Some(WorkspaceBox {
            min: [0.0; 3],
            max: [1.0, -1.0, 1.0],
        }),
        ..config()
    });
    assert!(e.contains("`workspace`"), "{e}");
    let e = bad(SafetyConfig {
        obstacles: vec![Obstacle::Sphere {
            radius: 0.0,
            position: [0.0; 3],
        }],
        ..config()
    });
    assert!(e.contains("`obstacles[0]` (sphere)"), "{e}");
    let e = bad(SafetyConfig {
        allowed_contacts: vec![["panda_hand".into(), "panda_link9".into()]],
        ..config()
    });
    assert!(
        e.contains("`allowed_contacts[0]`") && e.contains("panda_link9"),
        "{e}"
    );
    let g = SafetyGuard::new(
        m.clone(),
        SafetyConfig {
            allowed_contacts: vec![["panda_link0".into(), "panda_hand".into()]],
            ..config()
        },
    )
    .unwrap();
    let pairs = g.world().checked_pairs();
    assert!(
        !pairs
            .iter()
            .any(|(a, b)| a == "panda_hand" && b == "panda_link0"
                || a == "panda_link0" && b == "panda_hand")
    );
}

/// Dense sampling, independent of the guard's step count and motion bound: a fixed 1.5 m lever
/// for every joint and `resolution` metres per sample.
fn dense_path(from: &[f64], to: &[f64], resolution: f64) -> impl Iterator<Item = Vec<f64>> {
    let motion: f64 = from.iter().zip(to).map(|(a, b)| (b - a).abs() * 1.5).sum();
    let n = ((motion / resolution).ceil() as usize).max(8);
    let (from, to) = (from.to_vec(), to.to_vec());
    (0..=n).map(move |s| {
        let t = s as f64 / n as f64;
        from.iter().zip(&to).map(|(a, b)| a + t * (b - a)).collect()
    })
}

/// Counts of the sweep property test, for the report.
#[derive(Debug, Default)]
struct SweepCounts {
    accepted: usize,
    clamped: usize,
    rejected_collision: usize,
    rejected_other: usize,
}

/// Deterministic uniform numbers for the sweep (the property is checked over a fixed, large
/// sample rather than shrunk cases, so its figures can be reported).
struct Lcg(u64);
impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

#[test]
fn guard_never_accepts_a_colliding_sweep_and_accepts_clear_ones() {
    let counts = sweep_property(scene_guard(), 10_000);
    // Both outcomes must be well represented for the property to mean anything.
    assert!(counts.accepted + counts.clamped > 1000, "{counts:?}");
    assert!(counts.rejected_collision > 300, "{counts:?}");
}

#[test]
fn commands_stopped_before_the_margin_never_collide_either() {
    let mut config = scene_guard().config().clone();
    config.stop_before_collision = true;
    let guard = SafetyGuard::new(panda(), config).unwrap();
    let counts = sweep_property(guard, 3_000);
    let plain = sweep_property(scene_guard(), 3_000);
    // The same commands: those the plain guard refuses for a collision part-way are now cut
    // short and executed, and every executed path was checked densely above.
    assert!(
        counts.clamped > plain.clamped + 200,
        "{counts:?} vs {plain:?}"
    );
    assert!(
        counts.rejected_collision < plain.rejected_collision,
        "{counts:?} vs {plain:?}"
    );
}

/// Random commands from random collision-free starts in the ten-obstacle scene, each checked
/// by `guard`: every executed path (accepted or clamped) must be clear under independent dense
/// sampling, and every collision refusal must have a real violation on its path.
fn sweep_property(mut guard: SafetyGuard, default_commands: usize) -> SweepCounts {
    let model = panda();
    // The independent checker: the same solids and scene, asked only "do any touch?".
    let mut checker = CollisionWorld::new(&model, &ten_obstacles(), Some(0.0), 0.02);
    let limits = model.arm_limits();
    let margin = guard.config().margin;
    let resolution = 0.003;
    // Same pairs as the guard, threshold widened by the dense sampling's resolution.
    let mut probe = guard.world().with_margin(margin + resolution);
    // `SKIL_GUARD_SWEEP=N,SEED` runs a longer or different sweep (the default is what CI runs).
    let (n_commands, seed) = std::env::var("SKIL_GUARD_SWEEP")
        .ok()
        .and_then(|v| {
            let (n, s) = v.split_once(',')?;
            Some((n.parse().ok()?, s.parse().ok()?))
        })
        .unwrap_or((default_commands, 0x5afe));
    let mut rng = Lcg(seed);
    let mut counts = SweepCounts::default();
    let mut starts = 0;
    let mut q0 = READY.to_vec();
    let mut w0 = 0.04;
    for i in 0..n_commands {
        // A new random collision-free start every 20 commands, so the scene is covered.
        if i % 20 == 0 {
            loop {
                let q: Vec<f64> = limits.iter().map(|l| rng.range(l.lower, l.upper)).collect();
                let w = rng.range(0.0, 0.08);
                let full = model.full_configuration(&q, Some(w), &[]).unwrap();
                if !checker.any_contact(&model.link_poses(&full).unwrap()) {
                    q0 = q;
                    w0 = w;
                    starts += 1;
                    break;
                }
            }
        }
        let target: Vec<f64> = q0.iter().map(|x| x + rng.range(-0.2, 0.2)).collect();
        let mut command = command_to(&target);
        if rng.unit() < 0.5 {
            command.gripper = Some(GripperCommand::Width(rng.range(0.0, 0.08)));
        }
        let state = state_at(&model, &q0, w0);
        let verdict = guard.check(&state, &command);
        let executed = match &verdict {
            Verdict::Accept => Some(command.clone()),
            Verdict::Clamp { command, .. } => Some(command.clone()),
            Verdict::Reject { .. } => None,
        };
        let from = model.full_configuration(&q0, Some(w0), &[]).unwrap();
        match (&verdict, executed) {
            (_, Some(c)) => {
                if matches!(verdict, Verdict::Accept) {
                    counts.accepted += 1;
                } else {
                    counts.clamped += 1;
                }
                let width = match c.gripper {
                    Some(GripperCommand::Width(w)) => Some(w),
                    _ => Some(w0),
                };
                let to = model
                    .full_configuration(&c.joint_targets, width, &[])
                    .unwrap();
                for q in dense_path(&from, &to, resolution) {
                    let poses = model.link_poses(&q).unwrap();
                    assert!(
                        !checker.any_contact(&poses),
                        "command #{i} was accepted ({verdict:?}) but its path touches at {q:?}"
                    );
                }
            }
            (Verdict::Reject { reason }, None) if reason.is_collision() => {
                counts.rejected_collision += 1;
                // Not a false alarm: somewhere on the path a pair really comes within the margin
                // (plus the dense sampling's own resolution and f32 rounding).
                let width = match command.gripper {
                    Some(GripperCommand::Width(w)) => Some(w),
                    _ => Some(w0),
                };
                let to = model.full_configuration(&target, width, &[]).unwrap();
                // The guard checked a speed-scaled prefix of this path, so its violation lies on
                // it too.
                let near = dense_path(&from, &to, resolution).any(|q| {
                    let poses = model.link_poses(&q).unwrap();
                    probe.first_violation(&poses).is_some()
                });
                assert!(
                    near,
                    "command #{i} rejected ({reason}) but its whole path is clear"
                );
            }
            (Verdict::Reject { .. }, None) => counts.rejected_other += 1,
            _ => unreachable!(),
        }
    }
    eprintln!(
        "guard sweep: {n_commands} commands from {starts} starts: {} accepted, {} clamped, {} \
         rejected for collision, {} rejected otherwise; no accepted path touches",
        counts.accepted, counts.clamped, counts.rejected_collision, counts.rejected_other
    );
    let stats = guard.stats();
    assert_eq!(stats.accepted as usize, counts.accepted);
    counts
}
