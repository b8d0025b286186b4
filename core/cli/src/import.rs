//! `coflyers import XML [-o OUT.toml] [--force]`: a CoFlyers parameters XML as our scenario TOML.

use std::path::{Component, Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use coflyers_abi::host::{plugin_name, plugin_params};
use coflyers_sim::import::{ImportOptions, Imported, default_name, import_file};

use crate::registry::builtin;

/// Arguments of `coflyers import`.
#[derive(Args)]
pub struct ImportArgs {
    /// The CoFlyers parameters XML file.
    pub xml: PathBuf,
    /// Where to write the scenario (default: print it to standard output).
    #[arg(short, long, value_name = "OUT.toml")]
    pub out: Option<PathBuf>,
    /// Overwrite OUT if it exists.
    #[arg(long)]
    pub force: bool,
    /// Directory of the STL files the XML's map models name (default: `stl` beside the XML's
    /// directory, as in the CoFlyers tree, when it exists). Written relative to OUT.
    #[arg(long, value_name = "DIR")]
    pub stl_dir: Option<PathBuf>,
    /// Directory of the terrain PNG (default: `terrain` beside the XML's directory when it
    /// exists). Written relative to OUT.
    #[arg(long, value_name = "DIR")]
    pub terrain_dir: Option<PathBuf>,
    /// The scenario's name (default: the file name without `parameters_`, in lower case).
    #[arg(long)]
    pub name: Option<String>,
}

/// `to` relative to the directory `from`, both made absolute and normalised lexically (so a
/// symlinked checkout gives the same text); `to` itself if they share no root.
pub fn relative(from: &Path, to: &Path) -> PathBuf {
    let abs = |p: &Path| -> PathBuf {
        let p = if p.is_absolute() {
            p.to_path_buf()
        } else {
            std::env::current_dir()
                .map(|d| d.join(p))
                .unwrap_or_else(|_| p.to_path_buf())
        };
        let mut out = PathBuf::new();
        for c in p.components() {
            match c {
                Component::ParentDir => {
                    out.pop();
                }
                Component::CurDir => {}
                c => out.push(c),
            }
        }
        out
    };
    let (from, to) = (abs(from), abs(to));
    let f: Vec<Component> = from.components().collect();
    let t: Vec<Component> = to.components().collect();
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return to;
    }
    let mut out = PathBuf::new();
    for _ in common..f.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c);
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    out
}

/// The import options `coflyers import` uses for `args` (also used to regenerate the shipped
/// `configs/imported/*.toml`).
pub fn options(args: &ImportArgs) -> ImportOptions {
    let out_dir = match &args.out {
        Some(out) => out
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
        None => PathBuf::from("."),
    };
    let dir = |given: &Option<PathBuf>, beside: &str| {
        let d = given.clone().or_else(|| {
            let d = args.xml.parent()?.join(beside);
            d.is_dir().then_some(d)
        })?;
        Some(if d.is_absolute() && given.is_some() {
            d.display().to_string()
        } else {
            relative(&out_dir, &d).display().to_string()
        })
    };
    let stl_dir = dir(&args.stl_dir, "../stl");
    let terrain_dir = dir(&args.terrain_dir, "../terrain");
    let plugins = builtin()
        .into_iter()
        .map(|vt| {
            let params = plugin_params(vt)
                .iter()
                // SAFETY: 'static strings of a plugin linked into this binary.
                .map(|p| unsafe { p.name.as_str() }.to_string())
                .collect();
            (plugin_name(vt).to_string(), params)
        })
        .collect();
    ImportOptions {
        name: args.name.clone().or_else(|| {
            args.xml
                .file_stem()
                .map(|s| default_name(&s.to_string_lossy()))
        }),
        stl_dir,
        terrain_dir,
        header: Vec::new(),
        plugins: Some(plugins),
    }
}

/// Imports `args.xml`.
pub fn import(args: &ImportArgs) -> Result<Imported> {
    Ok(import_file(&args.xml, &options(args))?)
}

/// Runs `coflyers import`.
pub fn run(args: ImportArgs) -> Result<()> {
    if let Some(out) = &args.out
        && out.exists()
        && !args.force
    {
        bail!(
            "{} exists: not overwritten (use --force to replace it)",
            out.display()
        );
    }
    let imported = import(&args)?;
    match &args.out {
        Some(out) => {
            if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
            std::fs::write(out, &imported.toml)
                .with_context(|| format!("writing {}", out.display()))?;
            println!("{} → {}", args.xml.display(), out.display());
            print_notes(&imported, &mut std::io::stdout());
        }
        None => {
            print!("{}", imported.toml);
            print_notes(&imported, &mut std::io::stderr());
        }
    }
    Ok(())
}

fn print_notes(imported: &Imported, w: &mut dyn std::io::Write) {
    if imported.notes.is_empty() {
        let _ = writeln!(w, "everything was imported");
        return;
    }
    let _ = writeln!(
        w,
        "not imported or not equivalent ({}):",
        imported.notes.len()
    );
    for n in &imported.notes {
        let _ = writeln!(w, "  - {n}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shared() -> PathBuf {
        coflyers_tests::data("coflyers")
    }

    fn configs() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/imported")
    }

    fn args(xml: PathBuf, out: Option<PathBuf>, force: bool) -> ImportArgs {
        ImportArgs {
            xml,
            out,
            force,
            stl_dir: None,
            terrain_dir: None,
            name: None,
        }
    }

    #[test]
    fn relative_paths() {
        assert_eq!(
            relative(Path::new("/a/b/c"), Path::new("/a/d/e")),
            PathBuf::from("../../d/e")
        );
        assert_eq!(
            relative(Path::new("/a/b"), Path::new("/a/b")),
            PathBuf::from(".")
        );
    }

    /// The command writes a scenario that loads, and refuses to overwrite it without --force.
    #[test]
    fn writes_refuses_overwrite_and_forces() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("sub/obstacles.toml");
        let xml = shared().join("xml/parameters_obstacles.xml");
        run(args(xml.clone(), Some(out.clone()), false)).unwrap();
        let text = std::fs::read_to_string(&out).unwrap();
        let s = coflyers_sim::scenario::load_file(&out, &[]).unwrap();
        assert_eq!(s.number, 10);
        assert_eq!(s.map.model.len(), 4);
        // The STL paths are written relative to the output and resolve to the shipped files.
        for m in &s.map.model {
            assert!(m.stl.is_file(), "{}", m.stl.display());
        }
        std::fs::write(&out, "changed").unwrap();
        let err = run(args(xml.clone(), Some(out.clone()), false)).unwrap_err();
        assert!(err.to_string().contains("--force"), "{err}");
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "changed");
        run(args(xml, Some(out.clone()), true)).unwrap();
        assert_eq!(std::fs::read_to_string(&out).unwrap(), text);
    }

    /// The shipped `configs/imported/*.toml` are what the importer writes today, with the
    /// options of `coflyers import XML -o configs/imported/<name>.toml` (run from the
    /// repository root).
    #[test]
    fn shipped_imported_configs_are_up_to_date() {
        let mut count = 0;
        let mut xmls: Vec<PathBuf> = std::fs::read_dir(shared().join("xml"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "xml"))
            .collect();
        xmls.sort();
        for xml in xmls {
            let name = default_name(&xml.file_stem().unwrap().to_string_lossy());
            let out = configs().join(format!("{name}.toml"));
            let imported = import(&args(xml.clone(), Some(out.clone()), false)).unwrap();
            let committed = std::fs::read_to_string(&out).unwrap_or_else(|e| {
                panic!("{}: {e}; regenerate with `coflyers import`", out.display())
            });
            assert!(
                committed == imported.toml,
                "{} is stale: regenerate it with `coflyers import {} -o {} --force`",
                out.display(),
                xml.display(),
                out.display()
            );
            // It loads from its place, and the files it names are there.
            let s = coflyers_sim::scenario::load_file(&out, &[]).unwrap();
            for m in &s.map.model {
                assert!(m.stl.is_file(), "{}: {}", out.display(), m.stl.display());
            }
            if let Some(png) = s.map.terrain.as_ref().and_then(|t| t.png.as_ref()) {
                assert!(png.is_file(), "{}: {}", out.display(), png.display());
            }
            count += 1;
        }
        assert_eq!(count, 12);
        let shipped = std::fs::read_dir(configs()).unwrap().count();
        assert_eq!(shipped, 12, "configs/imported holds exactly the 12 imports");
    }
}
