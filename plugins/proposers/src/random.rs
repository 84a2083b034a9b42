//! `random`: keypoints drawn uniformly inside the mask, at least a minimum distance apart.

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use skil_core::plugin::{
    KeypointProposer, ParamDoc, ParamReader, PluginError, PluginResult, Registry, kind,
};
use skil_core::types::{FeatureMap, Mask, Pixel};

use crate::{PREFIX, check_inputs};

const NAME: &str = "random";

/// Random sequential placement: the masked pixels in a seeded random order, each accepted when it
/// lies at least `min_distance` pixels from every keypoint accepted before it. Each keypoint is
/// thus uniform over the masked pixels still allowed when it is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomProposer {
    /// Smallest Euclidean distance between two keypoints, pixels.
    pub min_distance: f64,
}

impl Default for RandomProposer {
    fn default() -> Self {
        Self { min_distance: 4.0 }
    }
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::Proposer>(
        NAME,
        "uniformly random pixels inside the mask, a minimum distance apart",
        vec![ParamDoc::new(
            "min_distance",
            "float ≥ 0, pixels",
            "4.0",
            "smallest distance between two keypoints",
        )],
        |params| {
            let mut p = ParamReader::new(params, PREFIX);
            let min_distance = p.f64("min_distance", RandomProposer::default().min_distance)?;
            if !(min_distance.is_finite() && min_distance >= 0.0) {
                return Err(p.invalid(
                    "min_distance",
                    format!("must be a finite number ≥ 0, got {min_distance}"),
                ));
            }
            p.finish()?;
            Ok(Box::new(RandomProposer { min_distance }))
        },
    )
}

impl KeypointProposer for RandomProposer {
    fn propose(
        &mut self,
        features: &FeatureMap,
        mask: &Mask,
        count: usize,
        seed: u64,
    ) -> PluginResult<Vec<Pixel>> {
        check_inputs(NAME, features, mask, count)?;
        let mut order: Vec<Pixel> = mask.pixels().collect();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        let min2 = self.min_distance * self.min_distance;
        let mut chosen: Vec<Pixel> = Vec::with_capacity(count);
        for p in order {
            let far = chosen.iter().all(|q| {
                let (du, dv) = (p.u as f64 - q.u as f64, p.v as f64 - q.v as f64);
                du * du + dv * dv >= min2
            });
            if far {
                chosen.push(p);
                if chosen.len() == count {
                    return Ok(chosen);
                }
            }
        }
        Err(PluginError::failed(
            NAME,
            format!(
                "placed only {} of N = {count} keypoints at least {} px apart inside the mask \
                 ({} pixels); lower `{PREFIX}.min_distance`",
                chosen.len(),
                self.min_distance,
                mask.count()
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{flat_features, mask};

    #[test]
    fn keypoints_lie_in_the_mask_and_respect_the_minimum_distance() {
        let f = flat_features(64, 48);
        // A ring-shaped mask.
        let m = mask(64, 48, |u, v| {
            let r2 = (u as f64 - 32.0).powi(2) + (v as f64 - 24.0).powi(2);
            (100.0..400.0).contains(&r2)
        });
        for seed in 0..20 {
            let mut p = RandomProposer { min_distance: 6.0 };
            let px = p.propose(&f, &m, 12, seed).unwrap();
            assert_eq!(px.len(), 12);
            assert!(px.iter().all(|&q| m.get(q)), "seed {seed}");
            for (i, a) in px.iter().enumerate() {
                for b in &px[i + 1..] {
                    let d = ((a.u as f64 - b.u as f64).powi(2) + (a.v as f64 - b.v as f64).powi(2))
                        .sqrt();
                    assert!(d >= 6.0, "seed {seed}: {a:?} and {b:?} are {d} px apart");
                }
            }
            assert_eq!(px, p.propose(&f, &m, 12, seed).unwrap(), "not reproducible");
        }
    }

    #[test]
    fn draws_cover_the_mask_roughly_uniformly() {
        // Two equal halves of a mask: over many seeds, single draws land in each about half the
        // time (binomial, 400 draws: 3σ ≈ 30).
        let f = flat_features(20, 10);
        let m = mask(20, 10, |u, _| !(8..12).contains(&u));
        let mut left = 0;
        for seed in 0..400 {
            let px = RandomProposer::default().propose(&f, &m, 1, seed).unwrap();
            left += (px[0].u < 10) as i32;
        }
        assert!(
            (170..=230).contains(&left),
            "left half drawn {left} / 400 times"
        );
    }

    #[test]
    fn an_impossible_distance_is_an_error() {
        let f = flat_features(10, 10);
        let m = mask(10, 10, |_, _| true);
        let e = RandomProposer { min_distance: 20.0 }
            .propose(&f, &m, 2, 0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("only 1 of N = 2") && e.contains("min_distance"),
            "{e}"
        );
        let r = Registry::new();
        register(&r).unwrap();
        let e = r
            .create::<kind::Proposer>(NAME, &"min_distance = -2".parse().unwrap())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("keypoints.params.min_distance"), "{e}");
    }
}
