use toml::Table;

use super::*;

fn make(name: &str) -> Box<dyn Category> {
    category(name, &Table::new(), "scene.objects[0].params").unwrap()
}

#[test]
fn every_category_generates_valid_instances() {
    for name in CATEGORIES {
        let c = make(name);
        for seed in 0..20 {
            let bp = c
                .generate(seed)
                .unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
            assert_eq!(bp.category, name);
            assert!(bp.footprint.iter().all(|x| *x > 0.0) && bp.height > 0.0);
        }
    }
}

#[test]
fn instances_are_reproducible_and_differ_by_seed() {
    for name in CATEGORIES {
        let (a, b) = (make(name), make(name));
        // Train instances 0 and 1 vs test instances 100 and 101.
        for seed in [0, 1, 100, 101] {
            assert_eq!(
                a.generate(seed).unwrap(),
                b.generate(seed).unwrap(),
                "{name} {seed}"
            );
        }
        let train = a.generate(0).unwrap();
        for seed in [1, 100, 101] {
            let other = a.generate(seed).unwrap();
            assert_ne!(
                train.parts[0].colour, other.parts[0].colour,
                "{name}: colours differ"
            );
            if name != "zone" {
                assert_ne!(train.bodies, other.bodies, "{name}: sizes differ");
            }
        }
    }
}

#[test]
fn parts_frames_and_joints_of_the_task_categories() {
    let cup = make("cup").generate(0).unwrap();
    let parts: Vec<&str> = cup.parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(parts, ["body", "handle"]);
    for f in ["body", "handle", "rim"] {
        assert!(cup.find_frame(f).is_some(), "cup.{f}");
    }
    let bb = make("button_box").generate(0).unwrap();
    let j = bb.find_joint("button").unwrap();
    assert!(j.spring.is_some() && j.limits[1] > 0.02);
    let laptop = make("laptop").generate(3).unwrap();
    let lid = laptop.find_joint("lid").unwrap();
    assert!(lid.initial > 0.0 && lid.limits[1] > 1.5 && lid.friction > 0.0);
    assert!(laptop.find_frame("lid_edge").is_some());
    let mouse = make("mouse").generate(0).unwrap();
    assert!(matches!(
        mouse.bodies[0].colliders[0].shape,
        crate::shape::PartShape::ConvexHull { .. }
    ));
}

#[test]
fn ranges_shape_the_instances() {
    let params: Table = "radius = 0.04\nheight = [0.1, 0.1]".parse().unwrap();
    let c = category("cup", &params, "scene.objects[0].params").unwrap();
    for seed in 0..5 {
        let bp = c.generate(seed).unwrap();
        assert!((bp.height - 0.1).abs() < 1e-12);
        assert!((bp.footprint[1] - 0.04).abs() < 1e-12);
    }
}

#[test]
fn bad_categories_and_params_are_named() {
    let err = category("mug", &Table::new(), "scene.objects[2].params").unwrap_err();
    assert_eq!(
        err.to_string(),
        "`scene.objects[2].category`: unknown object category `mug` (known: cup, mouse, mouse_mat, \
         button_box, laptop, zone, box, cylinder, sphere)"
    );
    let params: Table = "radius = [0.05, 0.01]".parse().unwrap();
    let err = category("cup", &params, "scene.objects[0].params").unwrap_err();
    assert!(
        err.to_string()
            .starts_with("`scene.objects[0].params.radius`"),
        "{err}"
    );
}
