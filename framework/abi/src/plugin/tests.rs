//! Unit tests of the plugin-side views and the parameter reader, built without a host.

use super::*;
use crate::types::AbiFeatureShape;

#[test]
fn params_read_typed_values_and_reject_unknown_keys() {
    let mut p = Params::from_entries(
        vec![
            ("n", ParamValue::Integer(3)),
            ("scale", ParamValue::Integer(2)),
            ("name", ParamValue::String("x")),
            ("typo", ParamValue::Bool(true)),
        ],
        "",
    );
    assert_eq!(p.usize("n", 1).unwrap(), 3);
    assert_eq!(p.f64("scale", 0.5).unwrap(), 2.0);
    assert_eq!(p.str("name", "y").unwrap(), "x");
    assert!(!p.bool("absent", false).unwrap());
    let err = p.finish().unwrap_err();
    assert_eq!(err.kind(), &ErrorKind::Param { key: "typo".into() });
    assert_eq!(
        err.to_string(),
        "`typo`: unknown parameter (known: absent, n, name, scale)"
    );
}

#[test]
fn params_wrong_type_and_negative_are_param_errors() {
    let mut p = Params::from_entries(vec![("n", ParamValue::Integer(-1))], "");
    assert_eq!(
        p.u64("n", 0).unwrap_err().to_string(),
        "`n`: expected an integer ≥ 0, found -1"
    );
    let mut p = Params::from_entries(vec![("n", ParamValue::Other("[1]"))], "");
    assert_eq!(
        p.i64("n", 0).unwrap_err().to_string(),
        "`n`: expected an integer, found array, table or date"
    );
}

#[test]
fn views_check_their_lengths() {
    assert!(ImageRef::new(2, 2, &[0; 11]).is_err());
    assert!(ImageRef::new(0, 0, &[]).is_err());
    let img = ImageRef::new(2, 1, &[1, 2, 3, 4, 5, 6]).unwrap();
    assert_eq!(img.rgb(1, 0), [4, 5, 6]);
    let mask = MaskRef::new(2, 2, &[0, 1, 7, 0]).unwrap();
    assert_eq!(
        mask.pixels().collect::<Vec<_>>(),
        vec![Pixel::new(1, 0), Pixel::new(0, 1)]
    );
    assert!(mask.get(0, 1) && !mask.get(0, 0) && !mask.get(9, 9));
    assert!(ObsRef::new(2, 1, 0, &[0.0; 2], &[], &[0.0; 2]).is_ok());
    assert!(ObsRef::new(2, 1, 1, &[0.0; 2], &[0.0; 4], &[0.0; 2]).is_err());
}

#[test]
fn feature_cell_at_pixel_picks_the_covering_cell() {
    let shape = AbiFeatureShape {
        grid_h: 2,
        grid_w: 2,
        dim: 1,
        patch_size: 2,
        image_width: 4,
        image_height: 4,
    };
    let f = FeaturesRef::new(shape, &[0.0, 1.0, 2.0, 3.0]).unwrap();
    assert_eq!(f.cell_at_pixel(0, 0), &[0.0]);
    assert_eq!(f.cell_at_pixel(3, 0), &[1.0]);
    assert_eq!(f.cell_at_pixel(1, 2), &[2.0]);
    assert_eq!(f.cell_at_pixel(3, 3), &[3.0]);
    assert!(FeaturesRef::new(shape, &[0.0; 3]).is_err());
}
