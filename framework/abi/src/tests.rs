//! In-process tests of the whole boundary: plugins exported by this test binary, loaded through
//! [`host::Library::from_declaration`] exactly as a shared library's declaration would be.

use core::ffi::c_void;

use crate::host::{
    CallErrorKind, FeatureInput, HostParam, HostParams, Library, LoadError, MaskInput, ObsInput,
};
use crate::*;

/// Feature = red channel / 255 per pixel; panics on 13-pixel-wide images, fails on 7-wide ones.
struct RedChannel {
    scale: f32,
}

impl FeatureExtractor for RedChannel {
    const NAME: &'static str = "red";
    const DESCRIPTION: &'static str = "the red channel";
    const PARAMS: &'static [AbiParamDoc] = &[AbiParamDoc::new(
        "scale",
        "float",
        "1.0",
        "multiplies the feature",
    )];
    fn create(mut params: Params<'_>) -> Result<Self, Error> {
        let scale = params.f64("scale", 1.0)? as f32;
        params.finish()?;
        Ok(Self { scale })
    }
    fn backbone_id(&self) -> BackboneId {
        BackboneId {
            model: "red".into(),
            weights: format!("scale={}", self.scale),
        }
    }
    fn feature_dim(&self) -> usize {
        1
    }
    fn extract(&mut self, image: ImageRef<'_>) -> Result<FeatureBuf, Error> {
        match image.width() {
            13 => panic!("thirteen is unlucky"),
            7 => return Err("seven is refused".into()),
            _ => {}
        }
        let data = image
            .data()
            .chunks_exact(3)
            .map(|p| p[0] as f32 / 255.0 * self.scale)
            .collect();
        FeatureBuf::new(
            image.height() as usize,
            image.width() as usize,
            1,
            1,
            (image.width(), image.height()),
            data,
        )
    }
}

/// The last `count` masked pixels.
struct LastPixels;

impl KeypointProposer for LastPixels {
    const NAME: &'static str = "last";
    const DESCRIPTION: &'static str = "the last masked pixels";
    const PARAMS: &'static [AbiParamDoc] = &[];
    fn create(params: Params<'_>) -> Result<Self, Error> {
        params.finish()?;
        Ok(Self)
    }
    fn propose(
        &mut self,
        features: FeaturesRef<'_>,
        mask: MaskRef<'_>,
        count: usize,
        seed: u64,
    ) -> Result<Vec<Pixel>, Error> {
        assert_eq!(features.dim(), 2, "test expects D = 2");
        let all: Vec<Pixel> = mask.pixels().collect();
        let _ = seed;
        Ok(all.iter().rev().take(count).copied().collect())
    }
}

/// Acts with the newest state, repeated `horizon` times; counts resets.
struct Echo {
    horizon: usize,
    resets: usize,
}

impl Policy for Echo {
    const NAME: &'static str = "echo";
    const DESCRIPTION: &'static str = "repeats the newest state";
    const PARAMS: &'static [AbiParamDoc] = &[AbiParamDoc::new(
        "horizon",
        "integer ≥ 1",
        "2",
        "steps per chunk",
    )];
    fn create(mut params: Params<'_>) -> Result<Self, Error> {
        let horizon = params.usize("horizon", 2)?;
        params.finish()?;
        Ok(Self { horizon, resets: 0 })
    }
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: 2,
            action_horizon: self.horizon,
            action_dim: 2,
        }
    }
    fn reset(&mut self) -> Result<(), Error> {
        self.resets += 1;
        Ok(())
    }
    fn act(&mut self, obs: ObsRef<'_>) -> Result<ActionChunkBuf, Error> {
        let last = obs.state(obs.frames() - 1);
        let mut data = Vec::new();
        for _ in 0..self.horizon {
            data.extend_from_slice(last);
        }
        data[0] += self.resets as f32 * 100.0;
        ActionChunkBuf::new(last.len(), data)
    }
}

export_plugin! {
    name: "test-plugins",
    description: "plugins of the skil-abi tests",
    feature_extractor: RedChannel,
    keypoint_proposer: LastPixels,
    policy: Echo,
}

fn library() -> Library {
    // SAFETY: the declaration is a static of this test binary.
    unsafe { Library::from_declaration(skil_plugin_declaration(), "in-process") }
        .expect("own declaration must load")
}

fn params(entries: &[(&str, HostParam)]) -> HostParams {
    let mut p = HostParams::new();
    for (k, v) in entries {
        p.push(*k, v.clone());
    }
    p
}

#[test]
fn declaration_describes_every_export() {
    let lib = library();
    assert_eq!(lib.name(), "test-plugins");
    assert_eq!(lib.description(), "plugins of the skil-abi tests");
    assert_eq!(lib.version(), env!("CARGO_PKG_VERSION"));
    let fe = lib
        .feature_extractor()
        .expect("exports an extractor")
        .info();
    assert_eq!(fe.name, "red");
    assert_eq!(fe.params.len(), 1);
    assert_eq!(fe.params[0].name, "scale");
    assert_eq!(fe.params[0].default, "1.0");
    assert_eq!(
        lib.keypoint_proposer().expect("proposer").info().name,
        "last"
    );
    let po = lib.policy().expect("policy").info();
    assert_eq!(
        (po.name.as_str(), po.params[0].ty.as_str()),
        ("echo", "integer ≥ 1")
    );
}

#[test]
fn feature_extractor_round_trip_copies_values() {
    let lib = library();
    let factory = lib.feature_extractor().expect("extractor");
    let mut fe = factory
        .create(&params(&[("scale", HostParam::Integer(2))]))
        .expect("create");
    assert_eq!(
        (fe.model(), fe.weights(), fe.feature_dim()),
        ("red", "scale=2", 1)
    );
    let rgb = [255, 0, 0, 51, 9, 9];
    let f = fe.extract(2, 1, &rgb).expect("extract");
    assert_eq!((f.shape.grid_h, f.shape.grid_w, f.shape.dim), (1, 2, 1));
    assert_eq!((f.shape.image_width, f.shape.image_height), (2, 1));
    assert_eq!(f.data, vec![2.0, 0.4]);
}

#[test]
fn params_errors_name_the_key() {
    let factory = library().feature_extractor().expect("extractor");
    let err = factory
        .create(&params(&[("scael", HostParam::Float(1.0))]))
        .unwrap_err();
    assert_eq!(
        err.kind,
        CallErrorKind::Param {
            key: "scael".into()
        }
    );
    assert_eq!(err.to_string(), "`scael`: unknown parameter (known: scale)");
    let err = factory
        .create(&params(&[("scale", HostParam::String("big".into()))]))
        .unwrap_err();
    assert_eq!(err.to_string(), "`scale`: expected a number, found string");
}

#[test]
fn panic_becomes_an_error_and_the_instance_stays_usable() {
    let factory = library().feature_extractor().expect("extractor");
    let mut fe = factory.create(&HostParams::new()).expect("create");
    let err = fe.extract(13, 1, &[0; 39]).unwrap_err();
    assert_eq!(err.kind, CallErrorKind::Panicked);
    assert_eq!(err.to_string(), "panicked: thirteen is unlucky");
    let err = fe.extract(7, 1, &[0; 21]).unwrap_err();
    assert_eq!(
        (err.kind, err.message.as_str()),
        (CallErrorKind::Failed, "seven is refused")
    );
    let f = fe
        .extract(1, 1, &[255, 0, 0])
        .expect("works after the panic");
    assert_eq!(f.data, vec![1.0]);
}

#[test]
fn malformed_host_input_is_refused_by_the_plugin() {
    let factory = library().feature_extractor().expect("extractor");
    let mut fe = factory.create(&HostParams::new()).expect("create");
    let err = fe.extract(2, 2, &[0; 5]).unwrap_err();
    assert_eq!(err.kind, CallErrorKind::InvalidInput);
    assert!(
        err.message.contains("expected 2×2×3 bytes"),
        "{}",
        err.message
    );
}

#[test]
fn proposer_round_trip_and_panic() {
    let mut kp = library()
        .keypoint_proposer()
        .expect("proposer")
        .create(&HostParams::new())
        .expect("create");
    let shape = AbiFeatureShape {
        grid_h: 1,
        grid_w: 1,
        dim: 2,
        patch_size: 2,
        image_width: 2,
        image_height: 2,
    };
    let features = FeatureInput {
        shape,
        data: &[0.5, 0.5],
    };
    let mask = MaskInput {
        width: 2,
        height: 2,
        data: &[true, false, true, true],
    };
    let px = kp.propose(features, mask, 2, 0).expect("propose");
    assert_eq!(px, vec![Pixel::new(1, 1), Pixel::new(0, 1)]);
    // The proposer's assertion fires on D = 1: caught, and the proposer still works after.
    let one = FeatureInput {
        shape: AbiFeatureShape { dim: 1, ..shape },
        data: &[0.5],
    };
    let err = kp.propose(one, mask, 2, 0).unwrap_err();
    assert_eq!(err.kind, CallErrorKind::Panicked);
    assert!(
        err.message.contains("test expects D = 2"),
        "{}",
        err.message
    );
    assert_eq!(kp.propose(features, mask, 1, 0).expect("again").len(), 1);
}

#[test]
fn policy_round_trip() {
    let factory = library().policy().expect("policy");
    let mut po = factory
        .create(&params(&[("horizon", HostParam::Integer(3))]))
        .expect("create");
    assert_eq!(po.info().action_horizon, 3);
    let obs = ObsInput {
        frames: 2,
        state_dim: 2,
        keypoints: 0,
        state: &[1.0, 2.0, 3.0, 4.0],
        descriptors: &[],
        stamps: &[0.0, 0.1],
    };
    let a = po.act(obs).expect("act");
    assert_eq!((a.dim, a.data), (2, vec![3.0, 4.0, 3.0, 4.0, 3.0, 4.0]));
    po.reset().expect("reset");
    assert_eq!(po.act(obs).expect("act").data[0], 103.0);
    let bad = ObsInput {
        stamps: &[0.0],
        ..obs
    };
    assert_eq!(po.act(bad).unwrap_err().kind, CallErrorKind::InvalidInput);
}

static FUTURE_HEADER: DeclarationHeader = DeclarationHeader {
    abi_version: ABI_VERSION + 41,
    layout_hash: 7,
};

#[test]
fn wrong_abi_version_is_refused_reading_only_the_header() {
    let decl = (&raw const FUTURE_HEADER).cast::<PluginDeclaration>();
    // SAFETY: the header is readable; nothing past it is read on a version mismatch.
    let err = unsafe { Library::from_declaration(decl, "libfuture.so") }.unwrap_err();
    assert_eq!(
        err,
        LoadError::AbiVersion {
            path: "libfuture.so".into(),
            plugin: ABI_VERSION + 41,
            host: ABI_VERSION
        }
    );
    let msg = err.to_string();
    assert!(msg.starts_with("libfuture.so: "), "{msg}");
    assert!(
        msg.contains(&format!("plugin ABI version {}", ABI_VERSION + 41)),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("host's ABI version {ABI_VERSION}")),
        "{msg}"
    );
}

static OTHER_LAYOUT: DeclarationHeader = DeclarationHeader {
    abi_version: ABI_VERSION,
    layout_hash: LAYOUT_HASH ^ 1,
};

#[test]
fn wrong_layout_hash_is_refused() {
    let decl = (&raw const OTHER_LAYOUT).cast::<PluginDeclaration>();
    // SAFETY: the header is readable; nothing past it is read on a hash mismatch.
    let err = unsafe { Library::from_declaration(decl, "libother.so") }.unwrap_err();
    assert!(matches!(err, LoadError::LayoutHash { plugin, host, .. }
        if plugin == LAYOUT_HASH ^ 1 && host == LAYOUT_HASH));
    assert!(err.to_string().contains("layout hash"), "{err}");
}

#[test]
fn null_declaration_is_refused() {
    // SAFETY: null is checked before any read.
    let err = unsafe { Library::from_declaration(core::ptr::null(), "libnull.so") }.unwrap_err();
    assert!(matches!(err, LoadError::Invalid { .. }), "{err:?}");
}

#[test]
fn layout_hash_tells_same_shaped_types_apart() {
    // AbiImage and AbiMask have the same fields and layout; their names differ.
    assert_ne!(AbiImage::LAYOUT, AbiMask::LAYOUT);
    assert_ne!(LAYOUT_HASH, 0);
}

// A hand-written vtable that breaks the protocol: unknown status, then a null buffer.
unsafe extern "C" fn rogue_extract(
    _: *mut c_void,
    image: *const AbiImage,
    out: *mut AbiFeatures,
    _: *mut AbiError,
) -> AbiStatus {
    // SAFETY: the host passes a valid image and a writable output (vtable contract).
    let width = unsafe { (*image).width };
    if width == 1 {
        return AbiStatus(77);
    }
    // SAFETY: as above.
    unsafe {
        (*out).data = AbiF32Buf {
            ptr: core::ptr::null_mut(),
            len: 3,
        }
    };
    AbiStatus::OK
}

static ROGUE_VTABLE: FeatureExtractorVTable = FeatureExtractorVTable {
    extract: rogue_extract,
    ..FeatureExtractorVTable::of::<RedChannel>()
};

static ROGUE: PluginDeclaration = PluginDeclaration::new(
    "rogue",
    "breaks the protocol",
    "0",
    &ROGUE_VTABLE,
    core::ptr::null(),
    core::ptr::null(),
    core::ptr::null(),
    core::ptr::null(),
);

#[test]
fn protocol_violations_are_errors_not_crashes() {
    // SAFETY: a static declaration of this binary.
    let lib = unsafe { Library::from_declaration(&ROGUE, "rogue") }.expect("loads");
    assert!(lib.keypoint_proposer().is_none() && lib.policy().is_none());
    let mut fe = lib
        .feature_extractor()
        .expect("extractor")
        .create(&HostParams::new())
        .expect("create");
    let err = fe.extract(1, 1, &[0; 3]).unwrap_err();
    assert_eq!(err.kind, CallErrorKind::Protocol);
    assert!(err.message.contains("unknown status 77"), "{}", err.message);
    let err = fe.extract(2, 1, &[0; 6]).unwrap_err();
    assert!(
        err.message
            .contains("null or misaligned buffer of length 3"),
        "{}",
        err.message
    );
}
