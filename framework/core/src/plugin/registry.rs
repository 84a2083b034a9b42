//! The plugin registry: factories by kind and name, built in or loaded from shared libraries.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};

use toml::Table;

use crate::spec::is_library_path;

use super::{
    Environment, FeatureExtractor, KeypointProposer, MaskSource, ParamDoc, PluginContext,
    PluginError, PluginResult, PointTracker, Policy, Robot,
};

/// The kinds of plugin a task spec can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PluginKind {
    /// Vision backbone (`[features] plugin`).
    FeatureExtractor,
    /// Keypoint proposer (`[keypoints] proposer`).
    KeypointProposer,
    /// Mask source (`[keypoints.mask] source`).
    MaskSource,
    /// Policy (`[policy] plugin`).
    Policy,
    /// Robot / HAL (`[robot] plugin`).
    Robot,
    /// Environment (`[task] environment`).
    Environment,
    /// Point tracker (`[tracker] plugin`).
    Tracker,
}

impl PluginKind {
    /// Every kind, in display order.
    pub const ALL: [PluginKind; 7] = [
        Self::FeatureExtractor,
        Self::KeypointProposer,
        Self::MaskSource,
        Self::Policy,
        Self::Robot,
        Self::Environment,
        Self::Tracker,
    ];
}

impl fmt::Display for PluginKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::FeatureExtractor => "feature extractor",
            Self::KeypointProposer => "keypoint proposer",
            Self::MaskSource => "mask source",
            Self::Policy => "policy",
            Self::Robot => "robot",
            Self::Environment => "environment",
            Self::Tracker => "point tracker",
        })
    }
}

/// Where a plugin comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PluginOrigin {
    /// Compiled into this program.
    BuiltIn,
    /// Loaded from a shared library at this (canonical) path.
    Library(PathBuf),
}

impl fmt::Display for PluginOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BuiltIn => f.write_str("built in"),
            Self::Library(p) => write!(f, "{}", p.display()),
        }
    }
}

/// What `skil plugins` shows about one plugin.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PluginInfo {
    /// The kind.
    pub kind: PluginKind,
    /// The name a spec uses.
    pub name: String,
    /// One line on what it does.
    pub description: String,
    /// Its parameters.
    pub params: Vec<ParamDoc>,
    /// Built in or the library it came from.
    pub origin: PluginOrigin,
}

/// A factory: builds a plugin from its context (its `params` table, validated, and the typed
/// values of the run such as the task spec).
pub type Factory<T> = Arc<dyn Fn(&PluginContext<'_>) -> PluginResult<Box<T>> + Send + Sync>;

/// A factory of any kind, as a shared library exports them.
#[derive(Clone)]
pub enum AnyFactory {
    /// A feature extractor factory.
    FeatureExtractor(Factory<dyn FeatureExtractor>),
    /// A keypoint proposer factory.
    KeypointProposer(Factory<dyn KeypointProposer>),
    /// A mask source factory.
    MaskSource(Factory<dyn MaskSource>),
    /// A policy factory.
    Policy(Factory<dyn Policy>),
    /// A robot factory.
    Robot(Factory<dyn Robot>),
    /// An environment factory.
    Environment(Factory<dyn Environment>),
    /// A point tracker factory.
    Tracker(Factory<dyn PointTracker>),
}

impl AnyFactory {
    /// The kind this factory builds.
    pub fn kind(&self) -> PluginKind {
        match self {
            Self::FeatureExtractor(_) => PluginKind::FeatureExtractor,
            Self::KeypointProposer(_) => PluginKind::KeypointProposer,
            Self::MaskSource(_) => PluginKind::MaskSource,
            Self::Policy(_) => PluginKind::Policy,
            Self::Robot(_) => PluginKind::Robot,
            Self::Environment(_) => PluginKind::Environment,
            Self::Tracker(_) => PluginKind::Tracker,
        }
    }
}

/// Ties a plugin kind to its trait object type, so registry calls are typed:
/// `registry.create::<kind::Proposer>("kmeans", &params)` returns a `Box<dyn KeypointProposer>`.
pub trait Kind: 'static {
    /// The trait object this kind builds.
    type Object: ?Sized + 'static;
    /// The runtime tag.
    const KIND: PluginKind;
    /// Wraps a typed factory.
    fn wrap(f: Factory<Self::Object>) -> AnyFactory;
    /// Unwraps a factory of this kind.
    fn unwrap(f: &AnyFactory) -> Option<Factory<Self::Object>>;
}

/// Marker types for [`Kind`].
pub mod kind {
    use super::*;

    macro_rules! kinds {
        ($($(#[$doc:meta])* $marker:ident => $variant:ident, $object:ty;)*) => {$(
            $(#[$doc])*
            #[derive(Debug, Clone, Copy)]
            pub struct $marker;
            impl Kind for $marker {
                type Object = $object;
                const KIND: PluginKind = PluginKind::$variant;
                fn wrap(f: Factory<Self::Object>) -> AnyFactory { AnyFactory::$variant(f) }
                fn unwrap(f: &AnyFactory) -> Option<Factory<Self::Object>> {
                    match f { AnyFactory::$variant(f) => Some(f.clone()), _ => None }
                }
            }
        )*};
    }

    kinds! {
        /// Feature extractors ([`FeatureExtractor`]).
        Features => FeatureExtractor, dyn FeatureExtractor;
        /// Keypoint proposers ([`KeypointProposer`]).
        Proposer => KeypointProposer, dyn KeypointProposer;
        /// Mask sources ([`MaskSource`]).
        Mask => MaskSource, dyn MaskSource;
        /// Policies ([`Policy`]).
        PolicyKind => Policy, dyn Policy;
        /// Robots ([`Robot`]).
        RobotKind => Robot, dyn Robot;
        /// Environments ([`Environment`]).
        Env => Environment, dyn Environment;
        /// Point trackers ([`PointTracker`]).
        TrackerKind => Tracker, dyn PointTracker;
    }
}

struct Entry {
    info: PluginInfo,
    factory: AnyFactory,
}

/// Factories by kind and name.
///
/// Shared libraries are loaded on first use of their path (or with [`Registry::load_library`]) and
/// never unloaded; their plugins are registered under the library's canonical path.
#[derive(Default)]
pub struct Registry {
    entries: RwLock<BTreeMap<(PluginKind, String), Entry>>,
}

impl fmt::Debug for Registry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.plugins()).finish()
    }
}

/// The registry key of a library path: its canonical form when it exists.
fn library_key(path: &Path) -> String {
    std::fs::canonicalize(path)
        .unwrap_or_else(|_| path.to_path_buf())
        .display()
        .to_string()
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    fn insert(&self, key: String, info: PluginInfo, factory: AnyFactory) -> PluginResult<()> {
        let mut entries = self.entries.write().unwrap_or_else(|e| e.into_inner());
        let slot = (info.kind, key);
        if entries.contains_key(&slot) {
            return Err(PluginError::failed(
                &slot.1,
                format!(
                    "a {} plugin named `{}` is already registered",
                    slot.0, slot.1
                ),
            ));
        }
        entries.insert(slot, Entry { info, factory });
        Ok(())
    }

    /// Registers a built-in plugin of kind `K`.
    pub fn register<K: Kind>(
        &self,
        name: &str,
        description: &str,
        params: Vec<ParamDoc>,
        factory: impl Fn(&PluginContext<'_>) -> PluginResult<Box<K::Object>> + Send + Sync + 'static,
    ) -> PluginResult<()> {
        let info = PluginInfo {
            kind: K::KIND,
            name: name.to_string(),
            description: description.to_string(),
            params,
            origin: PluginOrigin::BuiltIn,
        };
        self.insert(name.to_string(), info, K::wrap(Arc::new(factory)))
    }

    /// Loads a shared library (once) and registers every plugin it exports under its canonical
    /// path. Returns what it exports.
    pub fn load_library(&self, path: &Path) -> PluginResult<Vec<PluginInfo>> {
        let key = library_key(path);
        let already: Vec<PluginInfo> = self
            .plugins()
            .into_iter()
            .filter(
                |i| matches!(&i.origin, PluginOrigin::Library(p) if p.display().to_string() == key),
            )
            .collect();
        if !already.is_empty() {
            return Ok(already);
        }
        let exports = super::dynamic::load_library(path)?;
        let mut infos = Vec::with_capacity(exports.len());
        for (mut info, factory) in exports {
            info.origin = PluginOrigin::Library(PathBuf::from(&key));
            self.insert(key.clone(), info.clone(), factory)?;
            infos.push(info);
        }
        Ok(infos)
    }

    /// Information about the plugin of kind `kind` named (or at the library path) `name`, loading
    /// the library if needed.
    pub fn resolve(&self, kind: PluginKind, name: &str) -> PluginResult<PluginInfo> {
        let key = if is_library_path(name) {
            let path = Path::new(name);
            let exported = self.load_library(path)?;
            if !exported.iter().any(|i| i.kind == kind) {
                let kinds: Vec<String> = exported.iter().map(|i| i.kind.to_string()).collect();
                return Err(PluginError::Library {
                    path: path.to_path_buf(),
                    message: format!(
                        "exports no {kind} plugin (it exports: {})",
                        if kinds.is_empty() {
                            "nothing".to_string()
                        } else {
                            kinds.join(", ")
                        }
                    ),
                });
            }
            library_key(path)
        } else {
            name.to_string()
        };
        let entries = self.entries.read().unwrap_or_else(|e| e.into_inner());
        match entries.get(&(kind, key)) {
            Some(e) => Ok(e.info.clone()),
            None => Err(PluginError::Unknown {
                kind,
                name: name.to_string(),
                known: self.names_locked(&entries, kind),
            }),
        }
    }

    fn names_locked(
        &self,
        entries: &BTreeMap<(PluginKind, String), Entry>,
        kind: PluginKind,
    ) -> String {
        let names: Vec<&str> = entries
            .iter()
            .filter(|((k, _), _)| *k == kind)
            .map(|((_, n), _)| n.as_str())
            .collect();
        if names.is_empty() {
            "none".to_string()
        } else {
            names.join(", ")
        }
    }

    /// Builds the plugin of kind `K` named (or at the library path) `name` from its `params`
    /// alone (a context with no spec and no checkpoint).
    pub fn create<K: Kind>(&self, name: &str, params: &Table) -> PluginResult<Box<K::Object>> {
        self.create_in::<K>(name, &PluginContext::new(params))
    }

    /// Builds the plugin of kind `K` named (or at the library path) `name` from `context`.
    pub fn create_in<K: Kind>(
        &self,
        name: &str,
        context: &PluginContext<'_>,
    ) -> PluginResult<Box<K::Object>> {
        self.resolve(K::KIND, name)?;
        let key = if is_library_path(name) {
            library_key(Path::new(name))
        } else {
            name.to_string()
        };
        let factory = {
            let entries = self.entries.read().unwrap_or_else(|e| e.into_inner());
            entries
                .get(&(K::KIND, key))
                .and_then(|e| K::unwrap(&e.factory))
        };
        match factory {
            Some(f) => f(context),
            None => Err(PluginError::failed(name, "registered under the wrong kind")),
        }
    }

    /// Every registered plugin, by kind then name.
    pub fn plugins(&self) -> Vec<PluginInfo> {
        let entries = self.entries.read().unwrap_or_else(|e| e.into_inner());
        entries.values().map(|e| e.info.clone()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::{FeatureMap, Mask, Pixel};

    struct First;
    impl KeypointProposer for First {
        fn propose(
            &mut self,
            _: &FeatureMap,
            mask: &Mask,
            n: usize,
            _: u64,
        ) -> PluginResult<Vec<Pixel>> {
            Ok(mask.pixels().take(n).collect())
        }
    }

    fn registry() -> Registry {
        let r = Registry::new();
        r.register::<kind::Proposer>("first", "the first masked pixels", vec![], |_| {
            Ok(Box::new(First))
        })
        .unwrap();
        r
    }

    #[test]
    fn creates_registered_plugin_by_name() {
        let r = registry();
        let mut p = r.create::<kind::Proposer>("first", &Table::new()).unwrap();
        let f = FeatureMap::new(1, 1, 1, 1, (2, 1), vec![0.0]).unwrap();
        let px = p.propose(&f, &Mask::full(2, 1), 1, 0).unwrap();
        assert_eq!(px, vec![Pixel::new(0, 0)]);
    }

    #[test]
    fn unknown_name_lists_known_ones() {
        let r = registry();
        let err = r
            .create::<kind::Proposer>("kmeams", &Table::new())
            .err()
            .unwrap();
        assert_eq!(
            err.to_string(),
            "no keypoint proposer plugin named `kmeams` (registered: first)"
        );
        let err = r.resolve(PluginKind::Policy, "skil").unwrap_err();
        assert!(err.to_string().contains("(registered: none)"));
    }

    #[test]
    fn duplicate_registration_is_refused() {
        let r = registry();
        let again = r.register::<kind::Proposer>("first", "", vec![], |_| Ok(Box::new(First)));
        assert!(again.is_err());
    }

    #[test]
    fn library_paths_are_recognised() {
        assert!(is_library_path("target/release/libfoo.so"));
        assert!(is_library_path("foo.dylib"));
        assert!(!is_library_path("kmeans"));
    }
}
