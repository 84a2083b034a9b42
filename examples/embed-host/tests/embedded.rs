//! The host world drives the framework; the command stream is what the policy and guard imply.

use skil_example_embed_host::{AppHost, CommandLog, Host, Light, PhysicsSteps};
use skil_runtime::{Metrics, SkilSet};

#[test]
fn host_drives_framework_and_receives_the_guarded_command_stream() {
    let goal = [0.8f64, -0.5];
    let mut host = Host::new([goal[0] as f32, goal[1] as f32]);
    host.run(60);

    let log = host.world.resource::<CommandLog>().0.clone();
    assert_eq!(log.len(), 60, "one command per tick");
    // The first command is 30 % of the way from rest to the goal.
    assert!(
        (log[0][0] - 0.24).abs() < 1e-6 && (log[0][1] + 0.15).abs() < 1e-6,
        "{:?}",
        log[0]
    );
    // Each command is computed from the state the host reported, so the error to the goal
    // shrinks monotonically and the arm ends at the goal.
    let err = |c: &[f64; 2]| ((c[0] - goal[0]).powi(2) + (c[1] - goal[1]).powi(2)).sqrt();
    for w in log.windows(2) {
        assert!(err(&w[1]) <= err(&w[0]) + 1e-9, "{:?}", w);
    }
    let arm = host.arm();
    assert!(
        (arm.q[0] - goal[0]).abs() < 1e-3 && (arm.q[1] - goal[1]).abs() < 1e-3,
        "{arm:?}"
    );

    // The host's own systems and entities ran alongside.
    assert_eq!(host.world.resource::<PhysicsSteps>().0, 600);
    let mut lights = host.world.query::<&Light>();
    assert_eq!(lights.iter(&host.world).count(), 1);
    // The framework timed every set on every tick, host systems included.
    let m = host.world.resource::<Metrics>();
    for set in SkilSet::ORDER {
        assert_eq!(m.set(set).count, 60, "{set:?}");
    }
}

/// The `App` host with `SkilPlugin` is the bare-world host: the same commands, tick by tick,
/// and every set timed on every tick.
#[test]
fn the_bevy_app_host_with_skil_plugin_runs_the_same_control_loop() {
    let goal = [0.8f32, -0.5];
    let mut bare = Host::new(goal);
    bare.run(60);
    let mut app = AppHost::new(goal);
    app.run(60);
    let world = app.app.world();
    assert_eq!(
        world.resource::<CommandLog>().0,
        bare.world.resource::<CommandLog>().0
    );
    assert_eq!(world.resource::<PhysicsSteps>().0, 600);
    let m = world.resource::<Metrics>();
    for set in SkilSet::ORDER {
        assert_eq!(m.set(set).count, 60, "{set:?}");
    }
    let entities = world.resource::<skil_runtime::SkilEntities>();
    assert_ne!(entities.robot, entities.camera);
    assert_eq!(app.arm().q, bare.arm().q);
}
