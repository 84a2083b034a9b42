//! A third-party SKIL plugin library, built as a `cdylib` that depends on `skil-abi` alone.
//!
//! It exports two plugins through the C ABI (see `README.md` for building and naming it in a
//! spec):
//!
//! - feature extractor `colour-stats`: per-patch colour statistics — for each `patch_size ×
//!   patch_size` patch, the mean red, green and blue in [0, 1] and the patch centre's normalised
//!   image coordinates (x / width, y / height), so D = 5;
//! - keypoint proposer `farthest-point`: farthest-point sampling over the masked pixels, started
//!   at a seeded random pixel, with distances in normalised image coordinates plus an optional
//!   weighted feature distance;
//! - policy `extrapolate`: continues the robot state's last velocity over the action horizon
//!   (action k = s_T + k·(s_T − s_{T−1}) on the first `action_dim` state entries).
//!
//! All three take `panic_on_call = n` to panic on their n-th call (1-based; 0 = never), which the
//! framework's tests use to show that a panic is caught at the boundary.

use skil_abi::{
    AbiParamDoc, ActionChunkBuf, BackboneId, Error, FeatureBuf, FeatureExtractor, FeaturesRef,
    ImageRef, KeypointProposer, MaskRef, ObsRef, Params, Pixel, Policy, PolicyInfo,
};

/// Counts calls and panics on the configured one.
#[derive(Debug, Clone, Copy)]
struct PanicSwitch {
    on_call: u64,
    calls: u64,
}

impl PanicSwitch {
    fn read(params: &mut Params<'_>) -> Result<Self, Error> {
        Ok(Self {
            on_call: params.u64("panic_on_call", 0)?,
            calls: 0,
        })
    }

    fn tick(&mut self, what: &str) {
        self.calls += 1;
        if self.calls == self.on_call {
            panic!("{what}: panic_on_call = {} reached", self.on_call);
        }
    }
}

const PANIC_DOC: AbiParamDoc = AbiParamDoc::new(
    "panic_on_call",
    "integer ≥ 0",
    "0",
    "panic on this call (1-based; 0 = never), to test the boundary",
);

/// Per-patch colour statistics: mean RGB and normalised patch centre, D = 5.
#[derive(Debug)]
pub struct ColourStats {
    patch_size: u32,
    panic: PanicSwitch,
}

impl FeatureExtractor for ColourStats {
    const NAME: &'static str = "colour-stats";
    const DESCRIPTION: &'static str =
        "per-patch mean RGB in [0, 1] and normalised patch centre (x/w, y/h); D = 5";
    const PARAMS: &'static [AbiParamDoc] = &[
        AbiParamDoc::new(
            "patch_size",
            "integer ≥ 1, pixels",
            "8",
            "side of the square patches",
        ),
        PANIC_DOC,
    ];

    fn create(mut params: Params<'_>) -> Result<Self, Error> {
        let patch_size = params.u64("patch_size", 8)?;
        let patch_size = u32::try_from(patch_size)
            .ok()
            .filter(|&p| p >= 1)
            .ok_or_else(|| {
                Error::param(
                    "patch_size",
                    format!("expected an integer in 1..=4294967295, found {patch_size}"),
                )
            })?;
        let panic = PanicSwitch::read(&mut params)?;
        params.finish()?;
        Ok(Self { patch_size, panic })
    }

    fn backbone_id(&self) -> BackboneId {
        BackboneId {
            model: format!("colour-stats-p{}", self.patch_size),
            weights: "none".to_string(),
        }
    }

    fn feature_dim(&self) -> usize {
        5
    }

    fn extract(&mut self, image: ImageRef<'_>) -> Result<FeatureBuf, Error> {
        self.panic.tick("colour-stats extract");
        let (w, h, p) = (image.width(), image.height(), self.patch_size);
        let grid_w = w.div_ceil(p) as usize;
        let grid_h = h.div_ceil(p) as usize;
        let mut data = Vec::with_capacity(grid_h * grid_w * 5);
        for row in 0..grid_h as u32 {
            let (y0, y1) = (row * p, ((row + 1) * p).min(h));
            for col in 0..grid_w as u32 {
                let (x0, x1) = (col * p, ((col + 1) * p).min(w));
                let mut sum = [0u64; 3];
                for y in y0..y1 {
                    for x in x0..x1 {
                        let rgb = image.rgb(x, y);
                        for c in 0..3 {
                            sum[c] += u64::from(rgb[c]);
                        }
                    }
                }
                let n = (u64::from(x1 - x0) * u64::from(y1 - y0)) as f64 * 255.0;
                data.extend(sum.iter().map(|&s| (s as f64 / n) as f32));
                data.push(((x0 + x1) as f64 / 2.0 / f64::from(w)) as f32);
                data.push(((y0 + y1) as f64 / 2.0 / f64::from(h)) as f32);
            }
        }
        FeatureBuf::new(grid_h, grid_w, 5, p, (w, h), data)
    }
}

/// SplitMix64: a tiny, good-enough seeded generator. The framework's is `skil_core::rng`; this
/// crate keeps its own copy because it depends on skil-abi alone, as a plugin author's may.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Farthest-point sampling inside the mask, seeded.
#[derive(Debug)]
pub struct FarthestPoint {
    feature_weight: f64,
    panic: PanicSwitch,
}

impl KeypointProposer for FarthestPoint {
    const NAME: &'static str = "farthest-point";
    const DESCRIPTION: &'static str =
        "farthest-point sampling of distinct masked pixels from a seeded random start";
    const PARAMS: &'static [AbiParamDoc] = &[
        AbiParamDoc::new(
            "feature_weight",
            "float ≥ 0",
            "0.0",
            "weight of the squared feature distance added to the squared normalised pixel distance",
        ),
        PANIC_DOC,
    ];

    fn create(mut params: Params<'_>) -> Result<Self, Error> {
        let feature_weight = params.f64("feature_weight", 0.0)?;
        if !(feature_weight >= 0.0 && feature_weight.is_finite()) {
            return Err(Error::param(
                "feature_weight",
                format!("expected a finite number ≥ 0, found {feature_weight}"),
            ));
        }
        let panic = PanicSwitch::read(&mut params)?;
        params.finish()?;
        Ok(Self {
            feature_weight,
            panic,
        })
    }

    fn propose(
        &mut self,
        features: FeaturesRef<'_>,
        mask: MaskRef<'_>,
        count: usize,
        seed: u64,
    ) -> Result<Vec<Pixel>, Error> {
        self.panic.tick("farthest-point propose");
        let candidates: Vec<Pixel> = mask.pixels().collect();
        if count == 0 {
            return Ok(Vec::new());
        }
        if candidates.len() < count {
            return Err(Error::new(format!(
                "the mask selects {} pixels, fewer than the {count} distinct keypoints asked for",
                candidates.len()
            )));
        }
        let (w, h) = (f64::from(mask.width()), f64::from(mask.height()));
        let cell = |p: Pixel| features.cell_at_pixel(p.u, p.v);
        let distance = |a: Pixel, b: Pixel| {
            let du = (f64::from(a.u) - f64::from(b.u)) / w;
            let dv = (f64::from(a.v) - f64::from(b.v)) / h;
            let mut d = du * du + dv * dv;
            if self.feature_weight > 0.0 {
                let f: f64 = cell(a)
                    .iter()
                    .zip(cell(b))
                    .map(|(x, y)| f64::from(x - y).powi(2))
                    .sum();
                d += self.feature_weight * f;
            }
            d
        };
        let mut state = seed;
        let first = (splitmix64(&mut state) % candidates.len() as u64) as usize;
        let mut chosen = vec![candidates[first]];
        let mut nearest: Vec<f64> = candidates
            .iter()
            .map(|&c| distance(c, candidates[first]))
            .collect();
        while chosen.len() < count {
            // The farthest candidate from every chosen one; ties go to the first in row-major
            // order. Chosen pixels have distance 0 and every other pixel a positive one, so the
            // result is always a new pixel.
            let (best, _) =
                nearest
                    .iter()
                    .enumerate()
                    .fold((0, f64::NEG_INFINITY), |(bi, bd), (i, &d)| {
                        if d > bd { (i, d) } else { (bi, bd) }
                    });
            let pick = candidates[best];
            chosen.push(pick);
            for (n, &c) in nearest.iter_mut().zip(&candidates) {
                *n = n.min(distance(c, pick));
            }
        }
        Ok(chosen)
    }
}

/// Constant-velocity extrapolation of the robot state, as a minimal policy.
#[derive(Debug)]
pub struct Extrapolate {
    action_dim: usize,
    action_horizon: usize,
    panic: PanicSwitch,
}

impl Policy for Extrapolate {
    const NAME: &'static str = "extrapolate";
    const DESCRIPTION: &'static str =
        "continues the robot state's last velocity: action k = s_T + k·(s_T − s_{T−1})";
    const PARAMS: &'static [AbiParamDoc] = &[
        AbiParamDoc::new(
            "action_dim",
            "integer ≥ 1",
            "4",
            "actions are the first action_dim entries of the state",
        ),
        AbiParamDoc::new("action_horizon", "integer ≥ 1", "8", "actions per chunk"),
        PANIC_DOC,
    ];

    fn create(mut params: Params<'_>) -> Result<Self, Error> {
        let mut positive = |key: &str, default: usize| match params.usize(key, default)? {
            0 => Err(Error::param(key, "expected an integer ≥ 1, found 0")),
            n => Ok(n),
        };
        let action_dim = positive("action_dim", 4)?;
        let action_horizon = positive("action_horizon", 8)?;
        let panic = PanicSwitch::read(&mut params)?;
        params.finish()?;
        Ok(Self {
            action_dim,
            action_horizon,
            panic,
        })
    }

    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: 2,
            action_horizon: self.action_horizon,
            action_dim: self.action_dim,
        }
    }

    fn reset(&mut self) -> Result<(), Error> {
        Ok(())
    }

    fn act(&mut self, obs: ObsRef<'_>) -> Result<ActionChunkBuf, Error> {
        self.panic.tick("extrapolate act");
        let t = obs.frames() - 1;
        let last = obs.state(t);
        let prev = obs.state(t.saturating_sub(1));
        if last.len() < self.action_dim {
            return Err(Error::new(format!(
                "the robot state has {} values, fewer than action_dim = {}",
                last.len(),
                self.action_dim
            )));
        }
        let mut data = Vec::with_capacity(self.action_horizon * self.action_dim);
        for k in 1..=self.action_horizon {
            let k = k as f32;
            data.extend((0..self.action_dim).map(|i| last[i] + k * (last[i] - prev[i])));
        }
        ActionChunkBuf::new(self.action_dim, data)
    }
}

skil_abi::export_plugin! {
    name: "skil-example-third-party-plugin",
    description: "example third-party plugins: colour-stats features, farthest-point keypoints, \
                  extrapolate policy",
    feature_extractor: ColourStats,
    keypoint_proposer: FarthestPoint,
    policy: Extrapolate,
}

#[cfg(test)]
mod tests {
    use super::*;
    use skil_abi::{AbiFeatureShape, ParamValue};

    fn params<'a>(entries: Vec<(&'a str, ParamValue<'a>)>) -> Params<'a> {
        Params::from_entries(entries, "")
    }

    #[test]
    fn colour_stats_averages_each_patch() {
        let mut fe = ColourStats::create(params(vec![("patch_size", ParamValue::Integer(2))]))
            .expect("create");
        // 3×2 image: the left 2×2 patch is pure red, the right (partial, 1×2) patch white.
        let mut data = vec![0u8; 3 * 2 * 3];
        for v in 0..2 {
            data[(v * 3) * 3] = 255;
            data[(v * 3 + 1) * 3] = 255;
            data[(v * 3 + 2) * 3..(v * 3 + 3) * 3].copy_from_slice(&[255, 255, 255]);
        }
        let f = fe
            .extract(ImageRef::new(3, 2, &data).expect("image"))
            .expect("extract");
        let s = f.shape();
        assert_eq!((s.grid_h, s.grid_w, s.dim, s.patch_size), (1, 2, 5, 2));
        let cells: Vec<&[f32]> = f.data().chunks(5).collect();
        assert_eq!(cells[0], &[1.0, 0.0, 0.0, 1.0 / 3.0, 0.5]);
        assert_eq!(cells[1], &[1.0, 1.0, 1.0, 2.5 / 3.0, 0.5]);
    }

    #[test]
    fn zero_patch_size_names_the_key() {
        let err =
            ColourStats::create(params(vec![("patch_size", ParamValue::Integer(0))])).unwrap_err();
        assert_eq!(
            err.to_string(),
            "`patch_size`: expected an integer in 1..=4294967295, found 0"
        );
    }

    fn flat_features(w: u32, h: u32) -> (AbiFeatureShape, Vec<f32>) {
        let shape = AbiFeatureShape {
            grid_h: 1,
            grid_w: 1,
            dim: 1,
            patch_size: w.max(h),
            image_width: w,
            image_height: h,
        };
        (shape, vec![0.0])
    }

    #[test]
    fn farthest_point_spreads_distinct_pixels_inside_the_mask() {
        let (w, h) = (8u32, 8u32);
        let mask: Vec<u8> = (0..w * h).map(|i| u8::from(i % w >= 2)).collect();
        let (shape, f) = flat_features(w, h);
        let features = FeaturesRef::new(shape, &f).expect("features");
        let mask = MaskRef::new(w, h, &mask).expect("mask");
        let mut kp = FarthestPoint::create(params(vec![])).expect("create");
        let px = kp.propose(features, mask, 4, 7).expect("propose");
        assert_eq!(px.len(), 4);
        for (i, p) in px.iter().enumerate() {
            assert!(mask.get(p.u, p.v), "{p:?} outside the mask");
            assert!(!px[..i].contains(p), "{p:?} repeated");
        }
        // The same seed gives the same points; farthest-point sampling reaches the corners.
        assert_eq!(kp.propose(features, mask, 4, 7).expect("again"), px);
        assert!(px.iter().any(|p| p.u == 2 || p.u == 7));
        let err = kp.propose(features, mask, 49, 0).unwrap_err();
        assert!(err.message().contains("selects 48 pixels"), "{err}");
    }

    #[test]
    fn extrapolate_continues_the_last_velocity() {
        let mut po = Extrapolate::create(params(vec![
            ("action_dim", ParamValue::Integer(2)),
            ("action_horizon", ParamValue::Integer(2)),
        ]))
        .expect("create");
        let obs =
            ObsRef::new(2, 3, 0, &[1.0, 2.0, 9.0, 2.0, 4.0, 9.0], &[], &[0.0, 0.1]).expect("obs");
        let a = po.act(obs).expect("act");
        assert_eq!((a.dim(), a.data()), (2, &[3.0, 6.0, 4.0, 8.0][..]));
        let short = ObsRef::new(1, 1, 0, &[1.0], &[], &[0.0]).expect("obs");
        assert!(po.act(short).is_err());
        let err = Extrapolate::create(params(vec![("action_horizon", ParamValue::Integer(0))]))
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "`action_horizon`: expected an integer ≥ 1, found 0"
        );
    }

    #[test]
    fn panic_on_call_panics_exactly_once() {
        let mut kp = FarthestPoint::create(params(vec![("panic_on_call", ParamValue::Integer(2))]))
            .expect("create");
        let (shape, f) = flat_features(2, 2);
        let features = FeaturesRef::new(shape, &f).expect("features");
        let mask = MaskRef::new(2, 2, &[1; 4]).expect("mask");
        assert!(kp.propose(features, mask, 1, 0).is_ok());
        let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let _ = kp.propose(features, mask, 1, 0);
        }));
        assert!(caught.is_err());
        assert!(kp.propose(features, mask, 1, 0).is_ok());
    }
}
