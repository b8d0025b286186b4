//! Loads swarm plugins from shared libraries for the simulator and the commander.
//!
//! A plugin file is copied to a unique path before `dlopen` (the loader caches by path, so a
//! rebuilt plugin at the same path would otherwise keep running the old code), its entry symbol
//! `coflyers_plugin_entry_v1_<crate>` is found in the dynamic symbol table, and the vtable's ABI
//! version, size and layout hash are checked before anything is called.

mod entry;
mod library;

pub use entry::find_entry_symbol;
pub use library::{LoadError, LoadedLibrary, Plugin, vtable_params};
