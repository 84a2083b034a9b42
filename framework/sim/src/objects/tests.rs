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

#[test]
fn every_draw_of_in_range_parameters_builds_or_is_refused_up_front() {
    // Each parameter at the full width of its own limits: the categories must either refuse the
    // combination when they read it (naming a key) or build every instance, never panic.
    let full = [
        (
            "cup",
            "radius = [0.015, 0.15]\nheight = [0.03, 0.3]\nwall = [0.002, 0.02]\nhandle_radius = [0.01, 0.08]\nhandle_thickness = [0.003, 0.03]\nhandle_height = [0.2, 0.8]",
        ),
        (
            "cup",
            "radius = [0.015, 0.15]\nheight = [0.08, 0.3]\nwall = [0.002, 0.02]\nhandle_radius = [0.01, 0.08]\nhandle_thickness = [0.003, 0.03]\nhandle_height = [0.2, 0.8]",
        ),
        (
            "mouse",
            "length = [0.05, 0.2]\nwidth = [0.03, 0.075]\nheight = [0.015, 0.07]\nhump = [0.0, 0.6]",
        ),
        (
            "laptop",
            "depth = [0.08, 0.5]\nwidth = [0.1, 0.6]\nbase_thickness = [0.005, 0.05]\nlid_thickness = [0.003, 0.03]\nopen_limit = [0.5, 3.1]\nstart_angle = [0.0, 1.5]",
        ),
        (
            "button_box",
            "width = [0.05, 0.4]\ndepth = [0.04, 0.3]\nheight = [0.05, 0.4]\nbutton_radius = [0.005, 0.05]\nbutton_height = [0.02, 0.35]\nprotrusion = [0.01, 0.08]\nstiffness = [1.0, 5000.0]",
        ),
        (
            "button_box",
            "width = [0.05, 0.4]\ndepth = [0.04, 0.3]\nheight = [0.05, 0.4]\nbutton_radius = [0.005, 0.02]\nbutton_height = [0.02, 0.35]\nprotrusion = [0.01, 0.08]\nstiffness = [1.0, 5000.0]",
        ),
        (
            "mouse_mat",
            "length = [0.08, 0.5]\nwidth = [0.08, 0.5]\nthickness = [0.001, 0.02]",
        ),
    ];
    for (name, params) in full {
        let t: Table = params.parse().unwrap();
        let c = match category(name, &t, "scene.objects[0].params") {
            Ok(c) => c,
            Err(e) => {
                assert!(
                    e.to_string().starts_with("`scene.objects[0].params."),
                    "{e}"
                );
                continue;
            }
        };
        for seed in 0..300 {
            let built = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| c.generate(seed)));
            assert!(
                matches!(built, Ok(Ok(_))),
                "{name} instance {seed} of parameters read as valid did not build"
            );
        }
    }
}

#[test]
fn a_button_that_does_not_fit_its_housing_is_refused_at_its_key() {
    let t: Table = "height = [0.05, 0.1]\nbutton_radius = 0.04"
        .parse()
        .unwrap();
    let err = category("button_box", &t, "scene.objects[1].params").unwrap_err();
    assert_eq!(
        err.to_string(),
        "`scene.objects[1].params.button_radius`: a button of radius up to 0.04 m does not fit \
         a housing of width down to 0.12 m and height down to 0.05 m (both must be at least \
         2 × (radius + 0.005) m)"
    );
    // The largest default button in the smallest allowed housing still fits.
    let t: Table = "width = 0.06\nheight = 0.06".parse().unwrap();
    assert!(category("button_box", &t, "p").is_ok());
}

#[test]
fn a_handle_that_does_not_fit_its_cup_is_refused_at_its_key() {
    let t: Table = "height = [0.03, 0.1]\nhandle_thickness = 0.02"
        .parse()
        .unwrap();
    let err = category("cup", &t, "scene.objects[0].params").unwrap_err();
    assert!(
        err.to_string().starts_with(
            "`scene.objects[0].params.handle_radius`: a handle of radius 0.022 m and thickness \
             up to 0.02 m does not fit a cup of height down to 0.03 m"
        ),
        "{err}"
    );
    // Today's task cups (the default ranges) fit.
    assert!(category("cup", &Table::new(), "p").is_ok());
}
