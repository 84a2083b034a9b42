//! [`SimEnvironment`]: the `Environment` plugin that ties the simulator together. `reset`
//! builds the episode's scene, `render` gives the camera frame, `step` runs the physics steps of
//! one control period in the `Step` set of its own bevy schedule.

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};
use skil_core::plugin::{
    Environment, EnvironmentCamera, EpisodeSetup, JointBackend, ParamReader, PluginError,
    PluginResult, Registry, Split, TaskStatus, kind,
};
use skil_core::spec::{SpecError, SpecErrors, TaskSpec};
use skil_core::types::{CameraFrame, RobotDescription};
use skil_kinematics::RobotModel;
use skil_runtime::SkilSet;

use crate::camera::{RayCamera, RenderScene};
use crate::error::{SimError, SimResult};
use crate::objects::mix;
use crate::physics::StepRequest;
use crate::robot::{RobotAttachment, SimJointBackend, SimRobot, spawn_robot};
use crate::scene::{BuiltScene, CurrentScene, SceneConfig};
use crate::segment::{SegmentKind, SegmentTable};
use crate::spec::{Predicate, SimSpec};
use crate::step::step_physics;
use crate::success::SuccessCheck;
use crate::view::SceneView;

/// The label of the simulator's own schedule.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct SimTick;

/// Adds the simulator's systems to a host's `schedule`: the physics step in [`SkilSet::Step`].
pub fn add_sim_systems(schedule: &mut Schedule) {
    schedule.add_systems(step_physics.in_set(SkilSet::Step));
}

/// How far below the table top a task object must drop for the episode to count as failed.
const FELL_BELOW: f64 = 0.1;

/// The simulated world of a task spec.
pub struct SimEnvironment {
    config: SceneConfig,
    camera: RayCamera,
    world: World,
    schedule: Schedule,
    setup: EpisodeSetup,
    frame: u64,
    robot: Option<RobotAttachment>,
    success: SuccessCheck,
}

impl std::fmt::Debug for SimEnvironment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimEnvironment")
            .field("setup", &self.setup)
            .field("frame", &self.frame)
            .finish_non_exhaustive()
    }
}

impl SimEnvironment {
    /// The simulator of `spec`. Checks what only the simulator can: the categories and their
    /// parameters, every frame, part and joint the expert, the success predicates and the mask
    /// name, and that the camera sees the scene; errors are located in the spec's files.
    pub fn from_spec(spec: &TaskSpec) -> Result<Self, SpecErrors> {
        Self::from_sim_spec(spec, &SimSpec::from_task(spec)?)
    }

    /// Like [`SimEnvironment::from_spec`], with the simulator's sections of `spec` already
    /// parsed (`sim`), for callers that read them too.
    pub fn from_sim_spec(spec: &TaskSpec, sim: &SimSpec) -> Result<Self, SpecErrors> {
        let located = |e: SimError| -> SpecErrors { locate(spec, e).into() };
        let config = SceneConfig::from_spec(spec, sim).map_err(located)?;
        let camera = RayCamera::from_spec(spec).map_err(located)?;
        let world = World::new();
        let mut schedule = Schedule::new(SimTick);
        schedule.set_executor(SingleThreadedExecutor::new());
        add_sim_systems(&mut schedule);
        let mut env = Self {
            config,
            camera,
            world,
            schedule,
            setup: EpisodeSetup {
                seed: 0,
                split: Split::Train,
                situation: 0,
                instance: None,
            },
            frame: 0,
            robot: None,
            success: SuccessCheck::new(sim.success.as_ref()),
        };
        // A trial episode: the names the spec uses must exist in the scene it builds.
        let setup = env.setup.clone();
        env.build(&setup).map_err(located)?;
        let errors = check_references(spec, sim, &env.world);
        if !errors.is_empty() {
            return Err(SpecErrors(errors));
        }
        let frame = env.render_frame();
        let seen = frame
            .segmentation
            .as_ref()
            .is_some_and(|s| s.as_slice().iter().any(|&id| id != 0));
        if !seen {
            let key = if spec.camera.as_ref().is_some_and(|c| c.pose.is_some()) {
                "camera.pose"
            } else {
                "camera.look_at"
            };
            return Err(spec
                .error_at(
                    key,
                    "the camera sees nothing of the scene: no pixel hits the table or an object \
                     (check the camera's position and look_at or pose)",
                )
                .into());
        }
        Ok(env)
    }

    fn build(&mut self, setup: &EpisodeSetup) -> SimResult<BuiltScene> {
        let mut built = self.config.build(&mut self.world, setup)?;
        self.world.remove_resource::<SimRobot>();
        if let Some(robot) = &self.robot {
            spawn_robot(&mut self.world, robot, &mut built.segments)?;
            self.world.insert_resource(CurrentScene(built.clone()));
        }
        self.setup = setup.clone();
        self.frame = 0;
        Ok(built)
    }

    /// Puts the robot of `model` into the scene, at `home` (a full configuration), and returns
    /// the joint backend its HAL drives it through (`Hal::set_backend`). The robot is
    /// respawned in every episode at the positions the backend was last reset to.
    pub fn attach_robot(&mut self, model: RobotModel, home: &[f64]) -> SimResult<SimJointBackend> {
        let (attachment, backend) = RobotAttachment::new(model, home)?;
        let mut built = self.world.resource::<CurrentScene>().0.clone();
        spawn_robot(&mut self.world, &attachment, &mut built.segments)?;
        self.world.insert_resource(CurrentScene(built));
        self.robot = Some(attachment);
        Ok(backend)
    }

    /// The simulated world (physics resources and scene entities).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The simulated world, mutable (to apply forces in tests, or to add a robot).
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// Questions about the scene: frames, joints, objects.
    pub fn scene(&self) -> SceneView<'_> {
        SceneView::new(&self.world)
    }

    /// The scene of the current episode.
    pub fn current(&self) -> &BuiltScene {
        &self.world.resource::<CurrentScene>().0
    }

    /// The segmentation table of the current episode.
    pub fn segments(&self) -> &SegmentTable {
        &self.current().segments
    }

    /// The camera.
    pub fn camera(&self) -> &RayCamera {
        &self.camera
    }

    /// Replaces the camera (another resolution, lighting or depth noise).
    pub fn set_camera(&mut self, camera: RayCamera) {
        self.camera = camera;
    }

    /// The scene read from the spec.
    pub fn config(&self) -> &SceneConfig {
        &self.config
    }

    /// The current episode's setup.
    pub fn setup(&self) -> &EpisodeSetup {
        &self.setup
    }

    /// Renders the current state (frame counter advances; depth noise is seeded from the
    /// episode seed and the frame number).
    pub fn render_frame(&mut self) -> CameraFrame {
        // A robot reset since the last step shows at its new configuration.
        self.world
            .try_resource_scope(|world, mut robot: Mut<SimRobot>| {
                robot.apply_reset(&mut world.resource_mut::<crate::physics::Physics>());
            });
        let view = SceneView::new(&self.world);
        let items = view.render_items().unwrap_or_default();
        let built = &self.world.resource::<CurrentScene>().0;
        let palette = built.segments.palette(built.background);
        let labels = std::sync::Arc::new(built.segments.labels());
        let segment_poses = view.segment_poses(labels.len()).ok();
        let seed = mix(mix(self.config.seed, self.setup.seed), self.frame);
        self.frame += 1;
        let mut frame = self.camera.render(
            &RenderScene {
                items: &items,
                palette: &palette,
            },
            seed,
        );
        frame.labels = Some(labels);
        frame.segment_poses = segment_poses;
        frame
    }

    /// Advances the world by `dt` seconds (the physics steps of one control period).
    pub fn step_world(&mut self, dt: f64) {
        self.world.insert_resource(StepRequest(dt));
        self.schedule.run(&mut self.world);
    }

    /// Whether a task object fell off the table (below the table top by 10 cm).
    pub fn object_fell(&self) -> Option<String> {
        let view = self.scene();
        let top = self.current().table_top;
        view.objects()
            .into_iter()
            .filter(|o| o.kind == SegmentKind::Object)
            .find(|o| {
                view.frame_pose(&o.name)
                    .is_ok_and(|p| p.translation.z < top - FELL_BELOW)
            })
            .map(|o| o.name.clone())
    }
}

impl Environment for SimEnvironment {
    fn reset(&mut self, setup: &EpisodeSetup) -> PluginResult<()> {
        self.build(setup)?;
        Ok(())
    }

    fn render(&mut self) -> PluginResult<CameraFrame> {
        Ok(self.render_frame())
    }

    fn step(&mut self, dt: f64) -> PluginResult<()> {
        self.step_world(dt);
        Ok(())
    }

    fn status(&mut self) -> PluginResult<TaskStatus> {
        // A task object on the floor is a failure whatever the predicates say.
        if self.object_fell().is_some() {
            return Ok(TaskStatus {
                success: false,
                failed: true,
            });
        }
        Ok(TaskStatus {
            success: self.success.holds(&self.world)?,
            failed: false,
        })
    }

    fn camera(&self) -> Option<EnvironmentCamera> {
        Some(EnvironmentCamera {
            intrinsics: *self.camera.intrinsics(),
            extrinsics: *self.camera.extrinsics(),
            segmentation: true,
        })
    }

    fn connect_robot(
        &mut self,
        robot: &RobotDescription,
    ) -> PluginResult<Option<Box<dyn JointBackend>>> {
        let (model, home) = crate::robot::described_robot(robot)?;
        Ok(Some(Box::new(self.attach_robot(model, &home)?)))
    }
}

impl SimEnvironment {
    /// The task's success condition.
    pub fn success(&self) -> &SuccessCheck {
        &self.success
    }
}

/// Name of the simulator in the plugin registry (`task.environment = "sim"`).
pub const PLUGIN_NAME: &str = "sim";

/// Registers the simulator as the environment plugin `sim`. Its factory builds
/// [`SimEnvironment::from_spec`] from the task spec in its context (which `Runtime::from_spec`
/// gives every environment factory); it takes no parameters.
pub fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::Env>(
        PLUGIN_NAME,
        "the SKIL simulator: rapier3d physics, ray-cast RGB-D camera, procedural objects",
        vec![],
        |ctx| {
            ParamReader::new(ctx, "task.params").finish()?;
            let spec = ctx.spec().ok_or_else(|| {
                PluginError::failed(
                    PLUGIN_NAME,
                    "the simulator is built from a task spec ([scene], [camera], [success]); \
                     create it with a context that holds one",
                )
            })?;
            let env = SimEnvironment::from_spec(spec)
                .map_err(|e| PluginError::failed(PLUGIN_NAME, e.to_string()))?;
            Ok(Box::new(env))
        },
    )
}

/// A simulator error as a spec error at its key (or at `scene` when it has none).
pub fn locate(spec: &TaskSpec, e: SimError) -> SpecError {
    match e {
        SimError::Spec { key, message } => spec.error_at(&key, message),
        other => spec.error_at("scene", other.to_string()),
    }
}

/// Every frame, part, joint and object name the spec uses that the built scene lacks.
fn check_references(spec: &TaskSpec, sim: &SimSpec, world: &World) -> Vec<SpecError> {
    let view = SceneView::new(world);
    let segments = &world.resource::<CurrentScene>().0.segments;
    let mut errors = Vec::new();
    let mut frame = |name: &str, key: String| {
        if let Err(e) = view.frame_pose(name) {
            errors.push(spec.error_at(&key, e.to_string()));
        }
    };
    if let Some(expert) = &sim.expert {
        for (i, ph) in expert.phase.iter().enumerate() {
            if let Some(m) = &ph.move_to {
                frame(&m.frame, format!("expert.phase[{i}].move_to.frame"));
                if let Some(c) = &m.carried {
                    frame(c, format!("expert.phase[{i}].move_to.carried"));
                }
            }
            if let Some(o) = ph.wait.as_ref().and_then(|w| w.object.as_ref()) {
                frame(o, format!("expert.phase[{i}].wait.object"));
            }
        }
    }
    let mut joints = Vec::new();
    if let Some(success) = &sim.success {
        for (list, preds) in [("all", &success.all), ("any", &success.any)] {
            for (i, p) in preds.iter().enumerate() {
                let key = format!("success.{list}[{i}]");
                match p {
                    Predicate::ObjectInRegion { object, region, .. } => {
                        frame(object, format!("{key}.object"));
                        frame(region, format!("{key}.region"));
                    }
                    Predicate::PartInBox { part, .. } => frame(part, format!("{key}.part")),
                    Predicate::JointAbove { object, joint, .. }
                    | Predicate::JointAtLimit { object, joint, .. } => {
                        joints.push((object.clone(), joint.clone(), format!("{key}.joint")));
                    }
                    Predicate::Lifted { object, .. } => frame(object, format!("{key}.object")),
                    Predicate::Grasped(o) => frame(o, format!("{key}.grasped")),
                    Predicate::NotGrasped(o) => frame(o, format!("{key}.not_grasped")),
                }
            }
        }
    }
    for (object, joint, key) in joints {
        if let Err(e) = view.joint(&object, &joint) {
            errors.push(spec.error_at(&key, e.to_string()));
        }
    }
    if let Some(mask) = spec.keypoints.as_ref().and_then(|k| k.mask.as_ref())
        && mask.source == "sim-segmentation"
        && let Some(objects) = mask.params.get("objects").and_then(|v| v.as_array())
    {
        for (i, o) in objects.iter().enumerate() {
            if let Some(name) = o.as_str()
                && let Err(e) = segments.ids_of(name)
            {
                errors.push(spec.error_at(&format!("keypoints.mask.objects[{i}]"), e.to_string()));
            }
        }
    }
    errors
}

#[cfg(test)]
mod tests;
