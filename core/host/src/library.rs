//! A loaded plugin library and instances that keep it alive.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use coflyers_abi::host::{HostError, PluginInstance, check_vtable, plugin_name, plugin_params};
use coflyers_abi::{Capacity, ParamSpec, PluginVTable};

use crate::entry::find_entry_symbol;

/// Why a plugin could not be loaded or instantiated.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Entry { path: PathBuf, message: String },
    #[error("{path}: dlopen failed: {source}")]
    Open {
        path: PathBuf,
        source: libloading::Error,
    },
    #[error("{path}: incompatible plugin: {source}")]
    Abi {
        path: PathBuf,
        source: Box<HostError>,
    },
    #[error("{path}: plugin `{name}` could not be created: {source}")]
    Create {
        path: PathBuf,
        name: String,
        source: Box<HostError>,
    },
}

static GENERATION: AtomicU64 = AtomicU64::new(0);

/// A `dlopen`ed plugin library whose vtable passed the ABI checks.
///
/// The library was loaded from a private copy, removed from disk right after loading.
pub struct LoadedLibrary {
    vtable: *const PluginVTable,
    source: PathBuf,
    library: libloading::Library,
}

// SAFETY: the vtable is immutable static data of the library, which stays mapped while `self`
// lives; libloading::Library itself is Send + Sync.
unsafe impl Send for LoadedLibrary {}
unsafe impl Sync for LoadedLibrary {}

impl LoadedLibrary {
    /// Copies `path` to a unique temporary name, loads it and checks its vtable.
    pub fn load(path: &Path) -> Result<Arc<Self>, LoadError> {
        let io = |source| LoadError::Io {
            path: path.to_path_buf(),
            source,
        };
        let image = std::fs::read(path).map_err(io)?;
        let symbol = find_entry_symbol(&image).map_err(|message| LoadError::Entry {
            path: path.to_path_buf(),
            message,
        })?;
        let generation = GENERATION.fetch_add(1, Ordering::Relaxed);
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("plugin");
        let ext = path.extension().and_then(|s| s.to_str()).unwrap_or("so");
        let copy = std::env::temp_dir().join(format!(
            "coflyers-{stem}-{}-{generation}.{ext}",
            std::process::id()
        ));
        std::fs::write(&copy, &image).map_err(io)?;
        // SAFETY: loading runs the library's initialisers; plugins are trusted code by design.
        let opened = unsafe { libloading::Library::new(&copy) };
        let _ = std::fs::remove_file(&copy);
        let library = opened.map_err(|source| LoadError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        let mut name = symbol.into_bytes();
        name.push(0);
        // SAFETY: the symbol has the `extern "C" fn() -> *const PluginVTable` signature by the
        // ABI contract; the function pointer is used only while `library` lives.
        let vtable = unsafe {
            let entry: libloading::Symbol<'_, unsafe extern "C" fn() -> *const PluginVTable> =
                library
                    .get(name.as_slice())
                    .map_err(|source| LoadError::Open {
                        path: path.to_path_buf(),
                        source,
                    })?;
            entry()
        };
        if vtable.is_null() {
            return Err(LoadError::Entry {
                path: path.to_path_buf(),
                message: "entry returned a null vtable".into(),
            });
        }
        // SAFETY: non-null pointer into the loaded image.
        check_vtable(unsafe { &*vtable }).map_err(|e| LoadError::Abi {
            path: path.to_path_buf(),
            source: Box::new(e),
        })?;
        Ok(Arc::new(Self {
            vtable,
            source: path.to_path_buf(),
            library,
        }))
    }

    /// The checked vtable.
    pub fn vtable(&self) -> &PluginVTable {
        // SAFETY: valid while the library is loaded, i.e. while self lives.
        unsafe { &*self.vtable }
    }

    /// The path the library was loaded from.
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// Unloads the library now (it also unloads on drop).
    pub fn close(self) -> Result<(), libloading::Error> {
        self.library.close()
    }
}

/// A plugin instance plus whatever keeps its code loaded; static and dynamic plugins look the
/// same to callers through [`Plugin::instance`].
pub struct Plugin {
    // Field order matters: the instance is destroyed before the library is released.
    instance: PluginInstance,
    library: Option<Arc<LoadedLibrary>>,
}

impl Plugin {
    /// Instantiates a statically linked plugin.
    pub fn from_static(
        vtable: &'static PluginVTable,
        params: &[f64],
        capacity: Capacity,
    ) -> Result<Self, LoadError> {
        // SAFETY: a 'static vtable outlives any instance.
        let instance =
            unsafe { PluginInstance::create(vtable, params, capacity) }.map_err(|e| {
                LoadError::Create {
                    path: PathBuf::from("<built-in>"),
                    name: plugin_name(vtable).to_string(),
                    source: Box::new(e),
                }
            })?;
        Ok(Self {
            instance,
            library: None,
        })
    }

    /// Instantiates a plugin from a loaded library.
    pub fn from_library(
        lib: &Arc<LoadedLibrary>,
        params: &[f64],
        capacity: Capacity,
    ) -> Result<Self, LoadError> {
        // SAFETY: the Arc stored beside the instance keeps the vtable's image mapped.
        let instance =
            unsafe { PluginInstance::create(lib.vtable, params, capacity) }.map_err(|e| {
                LoadError::Create {
                    path: lib.source.clone(),
                    name: plugin_name(lib.vtable()).to_string(),
                    source: Box::new(e),
                }
            })?;
        Ok(Self {
            instance,
            library: Some(lib.clone()),
        })
    }

    /// The instance to step.
    pub fn instance(&mut self) -> &mut PluginInstance {
        &mut self.instance
    }

    /// The plugin's name.
    pub fn name(&self) -> &str {
        self.instance.name()
    }

    /// Declared parameters.
    pub fn params(&self) -> &[ParamSpec] {
        self.instance.params()
    }

    /// True if the code came from a shared library.
    pub fn is_dynamic(&self) -> bool {
        self.library.is_some()
    }
}

/// Declared parameters of a vtable (for validating a config before instantiating).
pub fn vtable_params(vt: &PluginVTable) -> &[ParamSpec] {
    plugin_params(vt)
}

impl coflyers_abi::host::PluginHandle for Plugin {
    fn instance(&mut self) -> &mut PluginInstance {
        &mut self.instance
    }
}
