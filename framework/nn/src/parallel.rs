//! The gradient of one batch computed in parts on the cores of one machine.
//!
//! A small network's training step is many small ops; burn parallelises inside each op, and on
//! 2 cores the second thread adds only 6–18 % to a CPU-preset SKIL step. Cutting the batch into
//! contiguous parts, each with its own copy of the model ([`Module::fork`]: its own autodiff
//! graph, since one graph takes one backward pass) and run as a task of rayon's pool, keeps both
//! cores busy: two half-batches take 28 ms where one batch of 64 takes 42 ms (criterion, one
//! sitting; `docs/results/performance.md`). On `std` threads of their own beside the pool the
//! same parts took 42 ms against 44: four threads then compete for two cores.
//!
//! Each part's loss is the mean over its samples, weighted by its share of the batch, so the
//! summed gradient is that of the batch's mean loss, up to the order of float additions. With
//! the dropout masks of [`DropoutStream::rows`](crate::DropoutStream::rows) and batch draws
//! made for the whole batch before it is cut, a step computes the same update in any number of
//! parts.

use std::num::NonZeroUsize;
use std::ops::Range;

use burn::module::Module;
use burn::optim::{GradientsAccumulator, GradientsParams};
use burn::tensor::{Device, Tensor};
use rayon::prelude::*;

use crate::NnError;

/// Environment variable that sets [`default_parts`] (a positive integer).
pub const PARTS_VAR: &str = "SKIL_TRAIN_PARTS";

/// The fewest samples a part gets by default. On 2 cores, CPU-preset SKIL steps in two parts
/// gave 0.93× the samples/s of one part at batch 32 (parts of 16), 1.12× at 64, 1.36× at 128
/// and 1.74× at 256 (`docs/results/performance.md`, "Scaling").
pub const MIN_PART_SAMPLES: usize = 32;

/// The default number of parts a CPU training step with batches of `batch_size` cuts each batch
/// into: `SKIL_TRAIN_PARTS` when set, else the cores available to the process, at most 2 (the
/// case measured; beyond two cores burn's own parallelism inside each op also grows, so more
/// parts are not assumed to help), and no more than leave [`MIN_PART_SAMPLES`] in each. An
/// unreadable `SKIL_TRAIN_PARTS` is an error naming it.
pub fn default_parts(batch_size: usize) -> Result<usize, NnError> {
    match std::env::var(PARTS_VAR) {
        Ok(v) => match v.trim().parse::<usize>() {
            Ok(n) if n >= 1 => Ok(n),
            _ => Err(NnError::Config(format!(
                "{PARTS_VAR}={v:?}: expected a positive integer"
            ))),
        },
        Err(std::env::VarError::NotPresent) => Ok(std::thread::available_parallelism()
            .map_or(1, NonZeroUsize::get)
            .min(2)
            .min(batch_size / MIN_PART_SAMPLES)
            .max(1)),
        Err(e) => Err(NnError::Config(format!("{PARTS_VAR}: {e}"))),
    }
}

/// The parts a training step on `device` with batches of `batch_size` runs in: `requested` when
/// given (at least 1), else [`default_parts`] on the CPU and 1 on other devices (there the
/// kernels of one part already have the device to themselves).
pub fn resolve_parts(
    requested: Option<usize>,
    device: &Device,
    batch_size: usize,
) -> Result<usize, NnError> {
    match requested {
        Some(k) => Ok(k.max(1)),
        None if device.clone().inner() == Device::flex() => default_parts(batch_size),
        None => Ok(1),
    }
}

/// `batch` samples cut into at most `parts` contiguous, non-empty ranges whose lengths differ by
/// at most one (the first ones longer); one range when `parts` ≤ 1, none for an empty batch.
pub fn batch_parts(batch: usize, parts: usize) -> Vec<Range<usize>> {
    let parts = parts.clamp(1, batch.max(1));
    let (base, extra) = (batch / parts, batch % parts);
    let mut start = 0;
    (0..parts)
        .map(|i| {
            let len = base + usize::from(i < extra);
            let r = start..start + len;
            start += len;
            r
        })
        .filter(|r| !r.is_empty())
        .collect()
}

/// The gradient and the loss value of a batch of `batch` samples whose mean loss over a range of
/// samples `loss` computes (on the model it is given), in the parts `parts` (from
/// [`batch_parts`]): the first part with `model`, each other one with a fork of `model` on
/// `device`, all as tasks of rayon's global pool. With one part it is
/// `loss(model, 0..batch).backward()`, unweighted and on the calling thread.
///
/// The returned loss is the batch's mean (the parts' weighted sum), read from the parts' scalars.
/// An error of any part is returned (the first part's first); a panic in a part is resumed here.
pub fn parallel_gradients<M, E, F>(
    model: &M,
    device: &Device,
    batch: usize,
    parts: &[Range<usize>],
    loss: F,
) -> Result<(GradientsParams, f32), E>
where
    M: Module + Sync,
    E: Send,
    F: Fn(&M, Range<usize>) -> Result<Tensor<1>, E> + Sync,
{
    let one = |m: &M, range: Range<usize>| -> Result<(GradientsParams, f32), E> {
        let mut value = loss(m, range.clone())?;
        if parts.len() > 1 {
            value = value * (range.len() as f64 / batch as f64);
        }
        let scalar = value.clone().into_scalar::<f32>();
        Ok((GradientsParams::from_grads(value.backward(), m), scalar))
    };
    match parts {
        [] => one(model, 0..batch),
        [only] => one(model, only.clone()),
        [_, rest @ ..] => {
            let replicas: Vec<M> = rest.iter().map(|_| model.clone().fork(device)).collect();
            let models: Vec<&M> = std::iter::once(model).chain(&replicas).collect();
            // The parts run as tasks of rayon's pool, the one burn's CPU kernels use, so a part
            // waiting on a kernel helps run the other part's instead of a fifth thread
            // competing for the cores. The collect keeps the parts' order.
            let results: Vec<_> = models
                .par_iter()
                .zip(parts)
                .map(|(m, r)| one(m, r.clone()))
                .collect();
            let mut acc = GradientsAccumulator::<M>::new();
            let mut total = 0.0f32;
            for r in results {
                let (grads, value) = r?;
                acc.accumulate(model, grads);
                total += value;
            }
            Ok((acc.grads(), total))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_batches_stay_whole_by_default() {
        if std::env::var_os(PARTS_VAR).is_some() {
            return; // the user's setting wins; nothing of the default to check
        }
        assert_eq!(default_parts(16).ok(), Some(1));
        assert_eq!(default_parts(63).ok(), Some(1));
        let cores = std::thread::available_parallelism().map_or(1, NonZeroUsize::get);
        assert_eq!(default_parts(64).ok(), Some(cores.clamp(1, 2)));
        assert_eq!(resolve_parts(Some(3), &Device::flex(), 8).ok(), Some(3));
        assert_eq!(resolve_parts(Some(0), &Device::flex(), 8).ok(), Some(1));
    }

    #[test]
    fn parts_cover_the_batch_in_order() {
        assert_eq!(batch_parts(64, 2), vec![0..32, 32..64]);
        assert_eq!(batch_parts(7, 3), vec![0..3, 3..5, 5..7]);
        assert_eq!(batch_parts(3, 8), vec![0..1, 1..2, 2..3]);
        assert_eq!(batch_parts(5, 1), vec![0..5]);
        assert_eq!(batch_parts(5, 0), vec![0..5]);
        assert!(batch_parts(0, 2).is_empty());
        for (b, k) in [(1, 1), (10, 4), (33, 2), (100, 7)] {
            let p = batch_parts(b, k);
            assert_eq!(p.first().map(|r| r.start), Some(0));
            assert_eq!(p.last().map(|r| r.end), Some(b));
            assert!(p.windows(2).all(|w| w[0].end == w[1].start));
        }
    }
}
