//! The guard's configuration from a task spec's `[safety]`, `[scene.table]` and `[task]`.

use super::SafetyConfig;
use skil_core::spec::TaskSpec;

impl SafetyConfig {
    /// Fills the limits from `[safety]`, the tick period from `task.control_hz`, and the table
    /// height from the top surface of `[scene.table]` (z of its `position`; 0 when the scene has a
    /// table without a position; no table plane when the spec has no table).
    pub fn from_spec(spec: &TaskSpec) -> Self {
        let defaults = SafetyConfig::default();
        // The table is the one fact of the environment's world the guard needs; it is read by key
        // so the guard does not depend on the simulator that owns `[scene]`.
        let table_height = spec.section_value("scene.table").map(|table| {
            let z = table.get("position").and_then(|p| p.get(2));
            z.and_then(|z| z.as_float().or_else(|| z.as_integer().map(|i| i as f64)))
                .unwrap_or(0.0)
        });
        let Some(s) = &spec.safety else {
            return SafetyConfig {
                table_height,
                tick_period: 1.0 / spec.task.control_hz,
                ..defaults
            };
        };
        SafetyConfig {
            workspace: s.workspace,
            margin: s.margin,
            max_ee_speed: s.max_ee_speed,
            max_joint_speed: s.max_joint_speed,
            obstacles: s.obstacles.clone(),
            stop_before_collision: s.stop_before_collision,
            table_height,
            tick_period: 1.0 / spec.task.control_hz,
            ..defaults
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Obstacle;

    #[test]
    fn limits_table_and_period_come_from_the_spec() {
        let text = "[task]\nname = \"t\"\ncontrol_hz = 20\n[robot]\nplugin = \"franka\"\n\
            [scene]\ntable = { size = [1.0, 1.0, 0.04], position = [0.5, 0.0, 0.02] }\n\
            [safety]\nmargin = 0.02\nmax_ee_speed = 0.3\n\
            obstacles = [{ sphere = { radius = 0.1, position = [0.5, 0.2, 0.3] } }]\n";
        let spec = TaskSpec::parse_str(text, std::path::Path::new("t.toml")).unwrap();
        let c = SafetyConfig::from_spec(&spec);
        assert_eq!(c.table_height, Some(0.02));
        assert_eq!(c.tick_period, 0.05);
        assert_eq!(c.margin, 0.02);
        assert_eq!(c.max_ee_speed, Some(0.3));
        assert_eq!(
            c.obstacles,
            vec![Obstacle::Sphere {
                radius: 0.1,
                position: [0.5, 0.2, 0.3]
            }]
        );
        c.validate().unwrap();
    }
}
