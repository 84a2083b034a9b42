//! Exponential moving average of module weights with Diffusion Policy's warm-up
//! (`diffusion_policy/model/diffusion/ema_model.py`).

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::Tensor;

use crate::NnError;

/// EMA of a module's float parameters, as Diffusion Policy's `EMAModel` with `update_after_step`
/// 0, `inv_gamma` 1, `power` 0.75, min 0, max 0.9999 (the defaults of [`Ema::new`]).
///
/// The `k`-th call of [`update`](Self::update) (k = 0, 1, …) uses decay
/// `d_k = 0` if `s ≤ 0`, else `clamp(1 − (1 + s/inv_gamma)^(−power), min, max)` with
/// `s = k − update_after_step − 1`, and sets `ema = d_k · ema + (1 − d_k) · θ`. So the first two
/// updates copy the weights, the third uses 1 − 2^(−0.75) ≈ 0.405, and the decay reaches 0.999
/// after ~10 k updates and the 0.9999 cap after ~216 k.
///
/// Every float parameter is averaged. DP copies, rather than averages, BatchNorm parameters and
/// parameters that do not require gradients; the SKIL modules have neither.
#[derive(Debug, Clone)]
pub struct Ema<M: Module> {
    model: M,
    step: usize,
    decay: f64,
    update_after_step: usize,
    inv_gamma: f64,
    power: f64,
    min_value: f64,
    max_value: f64,
}

struct Collect {
    tensors: Vec<Tensor<1>>,
}

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().detach();
        let n = t.shape().num_elements();
        self.tensors.push(t.reshape([n]));
    }
}

/// Reads every parameter once, which initialises lazily created ones.
struct Materialize;

impl ModuleVisitor for Materialize {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let _ = param.val();
    }
}

struct Blend {
    new: std::vec::IntoIter<Tensor<1>>,
    decay: f64,
    error: Option<String>,
    index: usize,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let index = self.index;
        self.index += 1;
        if self.error.is_some() {
            return param;
        }
        let Some(new) = self.new.next() else {
            self.error = Some(format!(
                "the model has fewer float parameters than the EMA copy (parameter {index})"
            ));
            return param;
        };
        let dims: [usize; D] = param.lazy_shape().dims();
        let n: usize = dims.iter().product();
        if new.dims()[0] != n {
            self.error = Some(format!(
                "parameter {index} has {} elements in the model but shape {dims:?} in the EMA copy",
                new.dims()[0]
            ));
            return param;
        }
        let d = self.decay;
        param.map(|old| {
            let new = new.to_device(&old.device()).reshape(dims);
            (old.mul_scalar(d) + new.mul_scalar(1.0 - d)).detach()
        })
    }
}

impl<M: Module> Ema<M> {
    /// An EMA starting from `model`'s weights (DP's deep copy), with DP's default schedule
    /// for SKIL (power 0.75, max 0.9999). The copy has gradients turned off.
    pub fn new(model: M) -> Self {
        Self::with_schedule(model, 0, 1.0, 0.75, 0.0, 0.9999)
    }

    /// An EMA with every schedule parameter given (see the type docs).
    pub fn with_schedule(
        model: M,
        update_after_step: usize,
        inv_gamma: f64,
        power: f64,
        min_value: f64,
        max_value: f64,
    ) -> Self {
        // A freshly initialised module's parameters are lazy, and a clone shares their pending
        // initialisation: `no_grad` on the copy would then switch gradients off for the
        // caller's module too. Initialise them first, so `no_grad` touches the copy only.
        model.visit(&mut Materialize);
        Self {
            model: model.no_grad(),
            step: 0,
            decay: 0.0,
            update_after_step,
            inv_gamma,
            power,
            min_value,
            max_value,
        }
    }

    /// An EMA with DP's default schedule that continues from a saved average: `model` holds the
    /// averaged weights after `step` updates (for resuming training from a checkpoint).
    pub fn resume(model: M, step: usize) -> Self {
        let mut ema = Self::new(model);
        ema.step = step;
        ema.decay = match step {
            0 => 0.0,
            s => ema.decay_at(s - 1),
        };
        ema
    }

    /// The decay the `optimization_step`-th update uses.
    pub fn decay_at(&self, optimization_step: usize) -> f64 {
        let s = optimization_step.saturating_sub(self.update_after_step + 1);
        if s == 0 {
            return 0.0;
        }
        let value = 1.0 - (1.0 + s as f64 / self.inv_gamma).powf(-self.power);
        value.min(self.max_value).max(self.min_value)
    }

    /// Blends `model`'s current weights into the average (call after each optimiser step).
    /// Fails, leaving the average unchanged, when `model` has another parameter structure.
    pub fn update(&mut self, model: &M) -> Result<(), NnError> {
        let decay = self.decay_at(self.step);
        let mut collect = Collect {
            tensors: Vec::new(),
        };
        model.visit(&mut collect);
        let count = collect.tensors.len();
        let mut blend = Blend {
            new: collect.tensors.into_iter(),
            decay,
            error: None,
            index: 0,
        };
        let blended = self.model.clone().map(&mut blend);
        if let Some(e) = blend.error {
            return Err(NnError::Mismatch(e));
        }
        if blend.index != count {
            return Err(NnError::Mismatch(format!(
                "the model has {count} float parameters but the EMA copy {}",
                blend.index
            )));
        }
        self.model = blended;
        self.decay = decay;
        self.step += 1;
        Ok(())
    }

    /// The averaged module (use it for evaluation).
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The averaged module, consuming the EMA.
    pub fn into_model(self) -> M {
        self.model
    }

    /// Updates done so far.
    pub fn step(&self) -> usize {
        self.step
    }

    /// The decay of the last update (0 before any).
    pub fn decay(&self) -> f64 {
        self.decay
    }
}
