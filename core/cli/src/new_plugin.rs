//! `coflyers new-plugin NAME`: a ready-to-build plugin crate with its parameters declared, made
//! from `plugins/template` (our counterpart of the original's generated `user_swarm` files).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;

/// The template plugin's source, compiled into this binary.
const TEMPLATE_LIB: &str = include_str!("../../../plugins/template/src/lib.rs");

/// Arguments of `coflyers new-plugin`.
#[derive(Args)]
pub struct NewPluginArgs {
    /// Plugin name: lower case, digits and `_`, starting with a letter (the config table is
    /// `swarm.<NAME>`).
    pub name: String,
    /// Directory to create (default: plugins/<NAME>).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Path of the coflyers-abi crate the plugin builds against (default: this checkout's).
    #[arg(long)]
    pub abi: Option<PathBuf>,
}

fn check_name(name: &str) -> Result<()> {
    let mut chars = name.chars();
    let ok = chars.next().is_some_and(|c| c.is_ascii_lowercase())
        && chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if !ok {
        bail!(
            "plugin name `{name}`: use lower case letters, digits and `_`, starting with a letter"
        );
    }
    Ok(())
}

/// `my_flock` → `MyFlock`.
fn camel(name: &str) -> String {
    name.split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut c = p.chars();
            c.next()
                .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                .unwrap_or_default()
        })
        .collect()
}

/// The generated `src/lib.rs`.
pub fn plugin_source(name: &str) -> String {
    TEMPLATE_LIB
        .replace("TemplateSwarm", &camel(name))
        .replace("\"template\"", &format!("\"{name}\""))
        .replace("swarm.template.", &format!("swarm.{name}."))
}

/// The generated `Cargo.toml` (a standalone crate: it has its own `[workspace]`).
pub fn plugin_manifest(name: &str, abi: &Path) -> String {
    format!(
        r#"[package]
name = "{name}"
version = "0.1.0"
edition = "2024"

[lib]
crate-type = ["cdylib", "rlib"]

[dependencies]
coflyers-abi = {{ path = "{}", features = ["std"] }}

# Standalone: build with `cargo build --release` in this directory.
[workspace]
"#,
        abi.display()
    )
}

/// Runs the `new-plugin` subcommand.
pub fn run(args: NewPluginArgs) -> Result<()> {
    check_name(&args.name)?;
    let dir = args
        .dir
        .unwrap_or_else(|| PathBuf::from("plugins").join(&args.name));
    if dir.exists() {
        bail!("{} already exists", dir.display());
    }
    let abi = match args.abi {
        Some(p) => p,
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../abi"),
    };
    let abi = abi.canonicalize().with_context(|| {
        format!(
            "coflyers-abi not found at {} (pass --abi PATH)",
            abi.display()
        )
    })?;
    std::fs::create_dir_all(dir.join("src"))
        .with_context(|| format!("creating {}", dir.display()))?;
    std::fs::write(dir.join("Cargo.toml"), plugin_manifest(&args.name, &abi))?;
    std::fs::write(dir.join("src/lib.rs"), plugin_source(&args.name))?;
    println!("created {}", dir.display());
    println!("  build:  (cd {} && cargo build --release)", dir.display());
    println!(
        "  fly:    coflyers sim SCENARIO --plugin {}/target/release/{}{}{}",
        dir.display(),
        std::env::consts::DLL_PREFIX,
        args.name,
        std::env::consts::DLL_SUFFIX
    );
    println!(
        "  params: [swarm.{}] in the scenario (see `coflyers plugins LIBRARY`)",
        args.name
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_checked_and_camel_cased() {
        assert!(check_name("my_flock2").is_ok());
        for bad in ["", "2x", "My", "a-b", "a b"] {
            assert!(check_name(bad).is_err(), "{bad}");
        }
        assert_eq!(camel("my_flock"), "MyFlock");
        let src = plugin_source("my_flock");
        assert!(
            src.contains("pub struct MyFlock")
                && src.contains("const NAME: &'static str = \"my_flock\";")
        );
        assert!(!src.contains("TemplateSwarm") && !src.contains("\"template\""));
    }
}
