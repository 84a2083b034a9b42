//! The plugin side: the safe traits a plugin implements, the views of host data its methods
//! receive, the owned results they return, and the parameter reader.
//!
//! Nothing here needs the host: a plugin can unit-test its implementation by building the views
//! with their `new` constructors and [`Params::from_entries`].

mod error;
mod features;
mod images;
mod obs;
mod params;
mod traits;

#[cfg(test)]
mod tests;

pub use error::{Error, ErrorKind};
pub(crate) use error::{lent_ref, lent_slice};
pub use features::{FeatureBuf, FeaturesRef};
pub use images::{ImageRef, MaskRef, Pixel};
pub use obs::{ActionChunkBuf, ObsRef};
pub use params::{ParamValue, Params};
pub use traits::{BackboneId, FeatureExtractor, KeypointProposer, Policy, PolicyInfo};
