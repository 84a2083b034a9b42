//! Kinematics checks against the in-tree robots' URDFs: known figures, an independent modified-DH
//! forward kinematics of the Panda, the Jacobian against finite differences, and the FK∘IK round
//! trip on random reachable poses of each arm.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

use super::*;
use crate::fixtures::{panda, sawyer, xarm_allegro};

/// Modified (Craig) DH forward kinematics of the Panda flange, written from FACTS.md's table and
/// nothing else: T = Π Rx(α_i) Tx(a_i) Rz(θ_i) Tz(d_i), then the flange 0.107 m along z.
fn panda_dh_flange(q: &[f64]) -> Matrix4<f64> {
    let a = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088];
    let d = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0];
    let alpha = [
        0.0, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2,
    ];
    let rx = |t: f64| {
        let (s, c) = t.sin_cos();
        Matrix4::new(
            1.0, 0.0, 0.0, 0.0, 0.0, c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0,
        )
    };
    let rz = |t: f64| {
        let (s, c) = t.sin_cos();
        Matrix4::new(
            c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        )
    };
    let tx = |x: f64| Matrix4::new_translation(&Vector3::new(x, 0.0, 0.0));
    let tz = |z: f64| Matrix4::new_translation(&Vector3::new(0.0, 0.0, z));
    let mut t: Matrix4<f64> = Matrix4::identity();
    for i in 0..7 {
        t = t * rx(alpha[i]) * tx(a[i]) * rz(q[i]) * tz(d[i]);
    }
    t * tz(0.107)
}

fn full(model: &RobotModel, arm: &[f64]) -> Vec<f64> {
    let zero = model.zero_configuration();
    let (_, _, hand) = model.split_configuration(&zero);
    model.full_configuration(arm, Some(0.0), hand).unwrap()
}

fn assert_pose(actual: &Isometry3<f64>, expected: &Matrix4<f64>, what: &str) {
    let m = actual.to_homogeneous();
    let err = (m - expected).abs().max();
    assert!(err < 1e-6, "{what}: FK\n{m}\nDH\n{expected}");
}

#[test]
fn panda_flange_at_zero_is_the_published_figure() {
    let m = panda();
    let q = vec![0.0; m.full_dof()];
    let flange = m.frame_pose("panda_link8", &q).unwrap();
    let p = flange.translation.vector;
    assert!((p - Vector3::new(0.088, 0.0, 0.926)).norm() < 1e-6, "{p}");
    // The flange points down (z axis along −z of the base) at the zero configuration.
    let z = flange.rotation * Vector3::z();
    assert!((z + Vector3::z()).norm() < 1e-6, "{z}");
    // The TCP sits 0.1034 m further along the flange's z.
    let tcp = m.tcp_pose(&q[..7]).unwrap().translation.vector;
    assert!(
        (tcp - Vector3::new(0.088, 0.0, 0.926 - 0.1034)).norm() < 1e-6,
        "{tcp}"
    );
}

#[test]
fn panda_matches_hand_computed_modified_dh_poses() {
    let m = panda();
    // Positions worked out from the DH table: a quarter turn of joint 1 swings the flange
    // offset (a7 = 0.088) onto +y; the elbow at −π/2 with the wrist at π/2 turns the forearm
    // (d5 = 0.384) horizontal and the elbow's return offset (a5 = −0.0825) upright, so
    // x = a4 + d5 + a7 and z = d1 + d3 + 0.0825 − 0.107 (flange pointing down).
    let cases: [([f64; 7], [f64; 3]); 3] = [
        (
            [FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.088, 0.926],
        ),
        (
            [0.0, 0.0, 0.0, -FRAC_PI_2, 0.0, FRAC_PI_2, 0.0],
            [0.0825 + 0.384 + 0.088, 0.0, 0.333 + 0.316 + 0.0825 - 0.107],
        ),
        (
            [
                0.0,
                -FRAC_PI_4,
                0.0,
                -3.0 * FRAC_PI_4,
                0.0,
                FRAC_PI_2,
                FRAC_PI_4,
            ],
            [0.306891, 0.0, 0.590282],
        ),
    ];
    for (q, expected) in cases {
        let flange = m.frame_pose("panda_link8", &full(&m, &q)).unwrap();
        let p = flange.translation.vector;
        assert!((p - Vector3::from(expected)).norm() < 1e-5, "q {q:?}: {p}");
        assert_pose(&flange, &panda_dh_flange(&q), &format!("q {q:?}"));
    }
}

#[test]
fn panda_matches_independent_dh_on_random_configurations() {
    let m = panda();
    let limits = m.arm_limits();
    let mut rng = skil_core::rng::SplitMix64::new(11);
    for _ in 0..200 {
        let q: Vec<f64> = limits.iter().map(|l| rng.range(l.lower, l.upper)).collect();
        let flange = m.frame_pose("panda_link8", &full(&m, &q)).unwrap();
        assert_pose(&flange, &panda_dh_flange(&q), &format!("q {q:?}"));
        // The TCP: hand rotated −π/4 about the flange z, then 0.1034 m along z.
        let tcp = m.tcp_pose(&q).unwrap();
        let expected = flange
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -FRAC_PI_4)
            * Translation3::new(0.0, 0.0, 0.1034);
        assert!(
            (tcp.to_homogeneous() - expected.to_homogeneous())
                .abs()
                .max()
                < 1e-9
        );
    }
}

#[test]
fn figures_of_the_other_arms() {
    // xArm6 at zero: the flange sits at (0.207, 0, 0.112) m pointing down (published home pose).
    let x = xarm_allegro();
    let flange = x.frame_pose("link6", &vec![0.0; x.full_dof()]).unwrap();
    let p = flange.translation.vector;
    assert!((p - Vector3::new(0.207, 0.0, 0.112)).norm() < 1e-6, "{p}");
    assert!((flange.rotation * Vector3::z() + Vector3::z()).norm() < 1e-6);
    assert_eq!(x.arm_dof(), 6);
    assert_eq!(x.hand_joints().len(), 16);
    // Sawyer: the shoulder (right_j1) is 0.08 + 0.237 m above the base and 0.081 m out along the
    // arm's x, which the base frame turns onto +y.
    let s = sawyer();
    assert_eq!(s.arm_dof(), 7);
    let shoulder = s.frame_pose("right_l1", &vec![0.0; s.full_dof()]).unwrap();
    let p = shoulder.translation.vector;
    assert!((p - Vector3::new(-0.05, 0.081, 0.317)).norm() < 1e-6, "{p}");
}

#[test]
fn jacobian_matches_finite_differences() {
    for m in [panda(), sawyer(), xarm_allegro()] {
        let limits = m.arm_limits();
        let q: Vec<f64> = limits
            .iter()
            .map(|l| 0.3 * l.lower.max(-PI) + 0.7 * l.upper.min(PI) - 0.2)
            .map(|x| x.clamp(-1.0, 1.0))
            .collect();
        let j = m.jacobian(&q).unwrap();
        assert_eq!(j.shape(), (6, m.arm_dof()));
        let p0 = m.tcp_pose(&q).unwrap();
        let h = 1e-6;
        for c in 0..m.arm_dof() {
            let mut qh = q.clone();
            qh[c] += h;
            let p1 = m.tcp_pose(&qh).unwrap();
            let v = (p1.translation.vector - p0.translation.vector) / h;
            let w = (p1.rotation * p0.rotation.inverse()).scaled_axis() / h;
            for r in 0..3 {
                assert!(
                    (j[(r, c)] - v[r]).abs() < 1e-4,
                    "{} linear {r},{c}",
                    m.name()
                );
                assert!(
                    (j[(r + 3, c)] - w[r]).abs() < 1e-4,
                    "{} angular {r},{c}",
                    m.name()
                );
            }
        }
    }
}

/// Solves IK for FK(q_target) from `seed`; `Some(errors)` when it converged.
fn round_trip(m: &RobotModel, target_q: &[f64], seed: &[f64], mode: IkMode) -> Option<(f64, f64)> {
    let target = m.tcp_pose(target_q).unwrap();
    let opts = IkOptions {
        mode,
        ..IkOptions::default()
    };
    let sol = m.solve_ik(&target, seed, &opts).ok()?;
    // Check with FK, independently of what the solver reports.
    let reached = m.tcp_pose(&sol.joints).unwrap();
    let dp = (reached.translation.vector - target.translation.vector).norm();
    let da = reached.rotation.angle_to(&target.rotation);
    let limits = m.arm_limits();
    assert!(sol.joints.iter().zip(&limits).all(|(x, l)| l.contains(*x)));
    Some((dp, if mode == IkMode::Full { da } else { 0.0 }))
}

fn unit_batch(len: usize) -> impl Strategy<Value = Vec<(Vec<f64>, Vec<f64>)>> {
    let pair = (
        prop::collection::vec(0.0..1.0f64, 7),
        prop::collection::vec(0.0..1.0f64, 7),
    );
    prop::collection::vec(pair, len)
}

fn lerp_limits(m: &RobotModel, u: &[f64]) -> Vec<f64> {
    m.arm_limits()
        .iter()
        .zip(u)
        .map(|(l, t)| {
            let (lo, hi) = (l.lower.max(-PI), l.upper.min(PI));
            // Stay 2 % inside the limits: a target exactly on a limit is reachable but the
            // solver's clamping makes it needlessly slow to converge.
            lo + (hi - lo) * (0.02 + 0.96 * t)
        })
        .collect()
}

/// Runs a batch of round trips and returns (converged, total, worst position, worst angle).
fn batch_rate(
    m: &RobotModel,
    batch: &[(Vec<f64>, Vec<f64>)],
    mode: IkMode,
) -> (usize, usize, f64, f64) {
    let mut ok = 0;
    let mut worst = (0.0f64, 0.0f64);
    for (t, s) in batch {
        let q = lerp_limits(m, t);
        let seed = lerp_limits(m, s);
        if let Some((dp, da)) = round_trip(m, &q, &seed, mode) {
            assert!(
                dp <= 1e-3 && da <= 1e-2,
                "{} converged outside tolerance",
                m.name()
            );
            ok += 1;
            worst = (worst.0.max(dp), worst.1.max(da));
        }
    }
    (ok, batch.len(), worst.0, worst.1)
}

proptest! {
    // A fixed generator seed: these are rate bars, and about 1 in 1500 random poses sits in a
    // basin the default restarts miss (see `ik_convergence_rate`), so freshly drawn batches of
    // 150 fail the 99 % bar by chance in about one run in a hundred.
    #![proptest_config(ProptestConfig {
        cases: 2,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x1c0f_fee0),
        ..ProptestConfig::default()
    })]

    /// FK∘IK: from a random seed, ≥ 99 % of random reachable poses converge within 1 mm and
    /// 0.01 rad, for each arm.
    #[test]
    fn ik_round_trip_converges_for_every_arm(batch in unit_batch(150)) {
        for m in [panda(), sawyer(), xarm_allegro()] {
            let (ok, n, wp, wa) = batch_rate(&m, &batch, IkMode::Full);
            eprintln!("IK full pose {}: {ok}/{n} converged, worst {wp:.2e} m {wa:.2e} rad", m.name());
            prop_assert!(ok * 100 >= n * 99, "{}: only {ok}/{n} converged", m.name());
        }
    }

    /// The same for position-only targets.
    #[test]
    fn position_only_ik_converges(batch in unit_batch(60)) {
        for m in [panda(), sawyer(), xarm_allegro()] {
            let (ok, n, _, _) = batch_rate(&m, &batch, IkMode::Position);
            prop_assert!(ok * 100 >= n * 99, "{}: only {ok}/{n} converged", m.name());
        }
    }
}

#[test]
fn unreachable_and_malformed_ik_requests_are_errors() {
    let m = panda();
    let seed = m.zero_configuration()[..7].to_vec();
    let far = Isometry3::translation(3.0, 0.0, 0.5);
    let err = m.solve_ik(&far, &seed, &IkOptions::default()).unwrap_err();
    assert!(matches!(err, IkError::OutOfReach { .. }), "{err}");
    assert!(err.to_string().contains("out of reach"), "{err}");
    // Inside the bound but beyond what the joint limits allow: the solver tries and gives up.
    // (Straight up, just inside the bound: farther from the shoulder than its links reach.)
    let behind = Isometry3::translation(0.0, 0.0, m.reach() - 0.01);
    let err = m
        .solve_ik(&behind, &seed, &IkOptions::default())
        .unwrap_err();
    assert!(matches!(err, IkError::NotConverged { .. }), "{err}");
    assert!(err.to_string().contains("out of reach"), "{err}");
    let nan = Isometry3::translation(f64::NAN, 0.0, 0.5);
    assert!(matches!(
        m.solve_ik(&nan, &seed, &IkOptions::default()),
        Err(IkError::Input(KinematicsError::NotFinite { .. }))
    ));
    let err = m
        .solve_ik(&far, &seed[..3], &IkOptions::default())
        .unwrap_err();
    assert_eq!(err.to_string(), "IK seed: expected 7 joint values, got 3");
    assert!(m.tcp_pose(&[0.0; 6]).is_err());
    assert!(m.link_poses(&[f64::NAN; 9]).is_err());
    assert!(m.jacobian(&[0.0; 8]).is_err());
}

#[test]
fn model_layout_and_groups() {
    let m = panda();
    assert_eq!(m.arm_dof(), 7);
    assert_eq!(m.full_dof(), 9);
    assert_eq!(m.base_link(), "panda_link0");
    assert_eq!(m.arm_joint_names()[0], "panda_joint1");
    let g = m.gripper().unwrap();
    assert_eq!(g.finger_positions(0.06), vec![0.03, 0.03]);
    assert!((g.width(&[0.03, 0.03]) - 0.06).abs() < 1e-12);
    let s = sawyer();
    let g = s.gripper().unwrap();
    // Fully open: both fingers at 0; closed as far as MetaWorld's limits let it: r 0.04, l −0.03.
    assert_eq!(g.finger_positions(0.08), vec![0.0, 0.0]);
    assert_eq!(g.finger_positions(0.0), vec![0.04, -0.03]);
    assert!((g.width(&[0.04, -0.03]) - 0.01).abs() < 1e-12);
    assert!((g.width_for_effort(-1.0) - 0.08).abs() < 1e-12);
    let x = xarm_allegro();
    assert_eq!(x.hand_joint_names()[0], "joint_0");
    assert_eq!(x.full_dof(), 22);
    // The default TCP is the end of the longest chain.
    let auto = RobotModel::from_urdf_str(
        include_str!("../../../robots/franka/urdf/panda.urdf"),
        "panda.urdf",
        &ModelLayout::default(),
    )
    .unwrap();
    assert_eq!(
        auto.arm_dof(),
        8,
        "the default TCP is a fingertip: 7 arm joints + 1 finger"
    );
    // Bad layouts name the link or joint.
    let bad = ModelLayout {
        tcp_link: Some("nope".into()),
        gripper: None,
    };
    let e = RobotModel::from_urdf_str(
        include_str!("../../../robots/franka/urdf/panda.urdf"),
        "panda.urdf",
        &bad,
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "URDF panda.urdf: TCP link `nope`: is not a link of the URDF"
    );
}

#[test]
fn clones_are_independent_and_models_are_shareable() {
    fn shareable<T: Send + Sync>() {}
    shareable::<RobotModel>();
    let m = panda();
    let c = m.clone();
    let q = [0.1, -0.3, 0.2, -2.0, 0.1, 1.5, 0.3];
    assert_eq!(m.tcp_pose(&q).unwrap(), c.tcp_pose(&q).unwrap());
    let other = c.tcp_pose(&[0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0]).unwrap();
    assert_ne!(m.tcp_pose(&q).unwrap(), other);
    // Queries through one model do not disturb the other.
    let _ = m.link_poses(&[0.5; 9]).unwrap();
    assert_eq!(c.tcp_pose(&q).unwrap(), m.tcp_pose(&q).unwrap());
}

#[test]
fn reports_for_the_cli() {
    let m = panda();
    let d = describe(&m);
    assert!(d.contains("robot `panda`"), "{d}");
    assert!(d.contains("panda_joint4") && d.contains("arm #4"), "{d}");
    assert!(d.contains("gripper: opening 0 – 0.0800 m"), "{d}");
    let fk = fk_report(&m, &[0.0; 7]).unwrap();
    assert!(fk.contains("panda_link8") && fk.contains("+0.9260"), "{fk}");
    assert!(fk.contains("warning: joint `panda_joint4`"), "{fk}");
    let e = fk_report(&m, &[0.0; 3]).unwrap_err().to_string();
    assert!(e.contains("expected 7 joint values, got 3"), "{e}");
    let target = pose_from_xyz_wxyz(&[0.5, 0.0, 0.4, 0.0, 1.0, 0.0, 0.0]).unwrap();
    let ik = ik_report(&m, &target, None).unwrap();
    assert!(ik.solved);
    let ik = ik.text;
    assert!(ik.contains("solution after"), "{ik}");
    let far = pose_from_xyz_wxyz(&[2.0, 0.0, 0.4, 1.0, 0.0, 0.0, 0.0]).unwrap();
    let ik = ik_report(&m, &far, None).unwrap();
    assert!(!ik.solved);
    let ik = ik.text;
    assert!(
        ik.contains("no solution") && ik.contains("not reachable either"),
        "{ik}"
    );
    assert!(pose_from_xyz_wxyz(&[0.0; 7]).is_err());
    assert!(pose_from_xyz_wxyz(&[0.0; 3]).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

    /// A damaged URDF (a span cut out, or replaced by arbitrary text) loads or fails with an
    /// error that names the source, never panics.
    #[test]
    fn damaged_urdfs_never_panic(start in 0.0..1.0f64, len in 0usize..80, junk in "[ -~]{0,12}") {
        let text = include_str!("../../../robots/franka/urdf/panda.urdf");
        let mut cut = (start * text.len() as f64) as usize;
        while !text.is_char_boundary(cut) {
            cut -= 1;
        }
        let mut end = (cut + len).min(text.len());
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        let damaged = format!("{}{junk}{}", &text[..cut], &text[end..]);
        if let Err(e) = RobotModel::from_urdf_str(&damaged, "damaged.urdf", &ModelLayout::default()) {
            prop_assert!(e.to_string().contains("damaged.urdf"), "{}", e);
        }
    }
}

/// A serial chain of `n` links joined by revolute joints, each link with an inertial, a visual and
/// a collision box (about 600 bytes a link).
fn chain_urdf(n: usize) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<robot name=\"chain\">\n");
    for i in 0..n {
        s += &format!(
            "<link name=\"l{i}\"><inertial><mass value=\"0.1\"/><inertia ixx=\"1\" ixy=\"0\" \
             ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial><visual><geometry><box \
             size=\"0.01 0.01 0.01\"/></geometry></visual><collision><origin xyz=\"0 0 0\" \
             rpy=\"0 0 0\"/><geometry><box size=\"0.01 0.01 0.01\"/></geometry></collision></link>\n"
        );
    }
    for i in 1..n {
        s += &format!(
            "<joint name=\"j{i}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{i}\"/>\
             <origin xyz=\"0.01 0 0\" rpy=\"0 0 0\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" \
             upper=\"1\" velocity=\"1\" effort=\"1\"/></joint>\n",
            i - 1
        );
    }
    s += "</robot>\n";
    s
}

/// A URDF of `n` bare links: a serial chain of revolute joints, or a star with every link a child
/// of the first.
fn bare_urdf(n: usize, star: bool) -> String {
    let mut s = String::from("<robot name=\"bare\">\n");
    for i in 0..n {
        s += &format!("<link name=\"l{i}\"/>\n");
    }
    for i in 1..n {
        let parent = if star { 0 } else { i - 1 };
        s += &format!(
            "<joint name=\"j{i}\" type=\"revolute\"><parent link=\"l{parent}\"/><child \
             link=\"l{i}\"/><origin xyz=\"0.01 0 0\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" \
             upper=\"1\" velocity=\"1\"/></joint>\n"
        );
    }
    s + "</robot>\n"
}

/// Seconds to turn a parsed URDF into a model (the tree checks, the default TCP, the k chains):
/// the best of five runs, to damp the noise of a shared machine (a 5 000-link build takes a few
/// milliseconds, so one preempted run would decide the ratio).
fn model_build_seconds(robot: &urdf_rs::Robot) -> f64 {
    (0..5)
        .map(|_| {
            let t = std::time::Instant::now();
            let tree = super::urdf::build_tree(robot, "bare.urdf").unwrap();
            let model = RobotModel::from_tree(tree, &ModelLayout::default()).unwrap();
            let secs = t.elapsed().as_secs_f64();
            drop(model);
            secs
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn building_a_model_is_linear_in_the_link_count() {
    // 8 times the links must take about 8 times as long; a quadratic step makes it 64 times.
    let (small, large) = (5_000, 40_000);
    for star in [false, true] {
        let parse = |n| urdf_rs::read_from_string(&bare_urdf(n, star)).unwrap();
        let (a, b) = (parse(small), parse(large));
        let (ta, tb) = (model_build_seconds(&a), model_build_seconds(&b));
        let ratio = tb / ta.max(1e-4);
        assert!(
            ratio < 24.0,
            "{} links took {tb:.3} s, {small} took {ta:.3} s: {ratio:.1} times as long for 8 times \
             the links (star: {star})",
            large
        );
    }
}

#[test]
fn a_urdf_of_twenty_thousand_links_loads_within_seconds() {
    let text = chain_urdf(20_000);
    let t = std::time::Instant::now();
    let m = RobotModel::from_urdf_str(&text, "chain.urdf", &ModelLayout::default()).unwrap();
    let secs = t.elapsed().as_secs_f64();
    assert_eq!(m.links().len(), 20_000);
    assert_eq!(m.arm_dof(), 19_999);
    assert!(secs < 30.0, "{secs:.1} s");
}

#[test]
fn urdfs_over_the_size_limits_are_refused_with_the_limit() {
    let many = bare_urdf(MAX_URDF_LINKS + 1, true);
    let e = UrdfTree::from_str(&many, "many.urdf").unwrap_err();
    assert!(matches!(e, KinematicsError::TooLarge { .. }), "{e}");
    let e = e.to_string();
    assert!(
        e.contains("many.urdf") && e.contains("<link> elements") && e.contains("100000"),
        "{e}"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.urdf");
    let file = std::fs::File::create(&path).unwrap();
    file.set_len(MAX_URDF_BYTES as u64 + 1).unwrap();
    let e = UrdfTree::from_file(&path).unwrap_err().to_string();
    assert!(
        e.contains("huge.urdf") && e.contains(&format!("limit is {MAX_URDF_BYTES}")),
        "{e}"
    );
}

#[test]
fn broken_xml_names_the_file_line_and_column() {
    let text = "<robot name='x'>\n  <link name='a'>\n  <link name='b'/>\n";
    let e = UrdfTree::from_str(text, "broken.urdf")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("URDF broken.urdf is malformed"), "{e}");
    assert!(e.contains("`<link>` opened at line 2, column 3"), "{e}");
    assert!(!e.contains("No elements found"), "{e}");
}

#[test]
fn ik_targets_beyond_reach_fail_at_once() {
    let m = panda();
    // The Panda's offsets from link 0 to the TCP add up to about 1.2 m.
    assert!(m.reach() > 1.0 && m.reach() < 1.6, "{}", m.reach());
    let seed = m.zero_configuration()[..7].to_vec();
    // The solver once spun forever on coordinates whose squares overflow; run it on a thread so
    // that a hang fails the test instead of stalling it.
    let (tx, rx) = std::sync::mpsc::channel();
    let model = m.clone();
    std::thread::spawn(move || {
        let far = pose_from_xyz_wxyz(&[5e307, 0.0, 0.4, 0.0, 1.0, 0.0, 0.0]).unwrap();
        let t = std::time::Instant::now();
        let r = model.solve_ik(&far, &seed, &IkOptions::default());
        let _ = tx.send((r, t.elapsed()));
    });
    let (r, took) = rx
        .recv_timeout(std::time::Duration::from_secs(20))
        .expect("IK of a target at 5e307 m did not return within 20 s");
    let e = r.unwrap_err();
    assert!(matches!(e, IkError::OutOfReach { .. }), "{e}");
    assert!(took.as_secs_f64() < 0.1, "{took:?}");
    let e = e.to_string();
    assert!(
        e.contains("5.000e307 m from the base link `panda_link0`") && e.contains("out of reach"),
        "{e}"
    );
    // Huge quaternion components are normalised without overflow.
    let p = pose_from_xyz_wxyz(&[0.5, 0.0, 0.4, 0.0, 1e308, 1e308, 0.0]).unwrap();
    assert!((p.rotation.coords.norm() - 1.0).abs() < 1e-12, "{p}");
}

#[test]
fn ik_report_refuses_a_wrong_seed_without_calling_the_pose_unreachable() {
    let m = panda();
    let target = pose_from_xyz_wxyz(&[0.5, 0.0, 0.4, 0.0, 1.0, 0.0, 0.0]).unwrap();
    let e = ik_report(&m, &target, Some(&[1.0, 2.0])).unwrap_err();
    assert_eq!(e.to_string(), "IK seed: expected 7 joint values, got 2");
    let far = pose_from_xyz_wxyz(&[5e307, 0.0, 0.4, 0.0, 1.0, 0.0, 0.0]).unwrap();
    let r = ik_report(&m, &far, None).unwrap();
    assert!(!r.solved);
    assert!(r.text.contains("out of reach"), "{}", r.text);
}

/// The measurement behind `IkOptions::default`'s doc comment: 10 000 random reachable poses per
/// arm from random seeds. Run with `cargo test -p skil-kinematics --lib ik_convergence_rate --
/// --ignored --nocapture` (about 90 s).
#[test]
#[ignore = "a measurement, about 90 s"]
fn ik_convergence_rate() {
    for m in [panda(), sawyer(), xarm_allegro()] {
        let mut rng = skil_core::rng::SplitMix64::new(12345);
        let (mut failed, mut attempts) = (0, 0);
        let n = 10_000;
        for _ in 0..n {
            let t: Vec<f64> = (0..7).map(|_| rng.range(0.0, 1.0)).collect();
            let s: Vec<f64> = (0..7).map(|_| rng.range(0.0, 1.0)).collect();
            let target = m.tcp_pose(&lerp_limits(&m, &t)).unwrap();
            match m.solve_ik(&target, &lerp_limits(&m, &s), &IkOptions::default()) {
                Ok(solution) => attempts += solution.attempts,
                Err(_) => failed += 1,
            }
        }
        let mean = attempts as f64 / (n - failed) as f64;
        eprintln!(
            "{}: {failed}/{n} did not converge, {mean:.2} attempts on average",
            m.name()
        );
    }
}
