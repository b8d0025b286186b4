//! `coflyers plugins`: what can fly, with every declared parameter.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use coflyers_abi::ParamSpec;

use crate::registry::{Choice, builtin};

/// Arguments of `coflyers plugins`.
#[derive(Args)]
pub struct PluginsArgs {
    /// Describe this plugin library instead of the built-in ones.
    pub library: Option<PathBuf>,
}

fn describe(name: &str, params: &[ParamSpec]) {
    println!("{name}");
    for p in params {
        // SAFETY: 'static strings of a loaded plugin image.
        let (n, u, d) = unsafe { (p.name.as_str(), p.unit.as_str(), p.doc.as_str()) };
        println!(
            "  {n:<12} = {:<10} [{}, {}] {u:<6} {d}",
            p.default, p.lower, p.upper
        );
    }
}

/// Prints plugins and parameters.
pub fn run(args: PluginsArgs) -> Result<()> {
    match args.library {
        Some(path) => {
            let c = Choice::resolve("", Some(&path))?;
            describe(&c.name(), &c.params());
        }
        None => {
            for vt in builtin() {
                let c = Choice::Static(vt);
                describe(&c.name(), &c.params());
            }
        }
    }
    Ok(())
}
