//! Importing a CoFlyers `parameters.xml` into our scenario format.
//!
//! The XML is read with roxmltree and evaluated as the original does (spec §1.1): a literal
//! pass over every value, then the values that reference `CoFlyers.*` (or the map) resolved in
//! passes with the original's skip rule, `__` names kept out of the result, `position__` as
//! the initial positions, multi-output names (`pos_shill-vel_shill`) from the shill generator
//! call, which becomes our `[map.shill]` settings. The result is mapped onto our
//! [`Scenario`](crate::scenario::Scenario) with every numeric parameter rounded to 12
//! decimals, as the original's `%.12f` write-out leaves it (initial positions, map models and
//! the terrain are not rounded), and written as TOML that our scenario loader reads. A value
//! computed from other values stays an `=` expression where that reproduces the rounded value
//! exactly, so `--set` overrides carry over to it as in the original. A random start
//! (`rand(...)` in `position__`) becomes `initial.kind = "uniform"` when it is a box. Whatever
//! has no place in our scenario (drawing settings, the Simulink section, non-numeric plugin
//! settings) is listed in [`Imported::notes`] and in the file's header.

mod emit;
mod error;
mod mapping;
mod matlab;
mod resolve;
mod xml;

use std::collections::BTreeSet;
use std::path::Path;

pub use error::ImportError;
pub use mapping::RandomStart;
pub use matlab::round12;
pub use xml::MAX_XML_DEPTH;

use crate::rng::SimRng;
use crate::scenario::{RngKind, Scenario, load_str};

/// Choices of an import.
#[derive(Clone, Debug, Default)]
pub struct ImportOptions {
    /// The scenario's `name` (default: the file stem without `parameters_`, or `parameters`).
    pub name: Option<String>,
    /// Directory written in front of each STL file name (relative to the TOML file's
    /// directory, or absolute); `None` writes the bare names.
    pub stl_dir: Option<String>,
    /// Directory written in front of the terrain PNG name, as `stl_dir`.
    pub terrain_dir: Option<String>,
    /// Extra header lines (e.g. the command that generated the file).
    pub header: Vec<String>,
    /// The swarm plugins that can fly, each with its parameter names: when given, a note says
    /// if the scenario's algorithm has no plugin or the plugin lacks some of its parameters.
    pub plugins: Option<Vec<(String, Vec<String>)>>,
}

/// The result of an import.
#[derive(Clone, Debug)]
pub struct Imported {
    /// The scenario TOML, header and notes included.
    pub toml: String,
    /// The scenario as our loader reads `toml`.
    pub scenario: Scenario,
    /// What could not be mapped, one sentence each.
    pub notes: Vec<String>,
    /// Set when the original draws its start positions at random.
    pub random_start: Option<RandomStart>,
}

/// The default scenario name for an XML file called `stem`: without `parameters_`, in
/// lower case.
pub fn default_name(stem: &str) -> String {
    stem.strip_prefix("parameters_")
        .unwrap_or(stem)
        .to_lowercase()
}

/// Reads and imports the XML file at `path`; errors name the file by its name only.
pub fn import_file(path: &Path, opts: &ImportOptions) -> Result<Imported, ImportError> {
    let text = std::fs::read_to_string(path).map_err(|error| ImportError::Io {
        file: path.to_path_buf(),
        error,
    })?;
    let label = path.file_name().map_or_else(
        || path.display().to_string(),
        |f| f.to_string_lossy().into_owned(),
    );
    let mut opts = opts.clone();
    if opts.name.is_none() {
        let stem = path.file_stem().map_or_else(
            || "imported".to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        opts.name = Some(default_name(&stem));
    }
    import_str(&text, &label, &opts)
}

/// Imports XML `text`; `label` names the file in errors and in the header.
pub fn import_str(text: &str, label: &str, opts: &ImportOptions) -> Result<Imported, ImportError> {
    let (top, params) = xml::read(text, label)?;
    let mut names = Vec::new();
    top.all_names(&mut names);
    let modules: BTreeSet<String> = names.into_iter().collect();
    let mut rng = SimRng::new(RngKind::Matlab, 0);
    let mut draw = || rng.uniform();
    let resolved = resolve::resolve(&params, modules, label, &mut draw)?;
    let name = opts
        .name
        .clone()
        .unwrap_or_else(|| default_name(label.trim_end_matches(".xml")));
    let mut mapped = mapping::map(&top, &params, &resolved, label, opts, &name)?;
    for r in &resolved.random {
        if !r.ends_with(".position__") {
            mapped.notes.push(format!(
                "`{r}` draws from `rand`: imported as one draw of MATLAB's stream from seed 0."
            ));
        }
    }
    let toml = render(label, opts, &mapped.notes, &mapped.sections);
    let load = |toml: &str| {
        load_str(toml, None, &[]).map_err(|error| ImportError::Load {
            file: label.to_string(),
            error: Box::new(error),
        })
    };
    let mut scenario = load(&toml)?;
    let plugin_notes = opts
        .plugins
        .as_ref()
        .map(|p| plugin_notes(&scenario, p))
        .unwrap_or_default();
    let toml = if plugin_notes.is_empty() {
        toml
    } else {
        mapped.notes.extend(plugin_notes);
        let toml = render(label, opts, &mapped.notes, &mapped.sections);
        scenario = load(&toml)?;
        toml
    };
    Ok(Imported {
        toml,
        scenario,
        notes: mapped.notes,
        random_start: mapped.random_start,
    })
}

/// Whether the scenario's algorithm can fly with the known `plugins`.
fn plugin_notes(s: &Scenario, plugins: &[(String, Vec<String>)]) -> Vec<String> {
    let name = &s.swarm_algorithm_type;
    let Some((_, params)) = plugins.iter().find(|(n, _)| n == name) else {
        return vec![format!(
            "no swarm plugin `{name}` is built in: the scenario loads, but `coflyers sim` cannot \
             run it until such a plugin exists (or one is given with --plugin)."
        )];
    };
    let unknown: Vec<&str> = s
        .swarm
        .get(name)
        .map(|t| {
            t.keys()
                .filter(|k| !params.contains(k))
                .map(String::as_str)
                .collect()
        })
        .unwrap_or_default();
    if unknown.is_empty() {
        return Vec::new();
    }
    vec![format!(
        "plugin `{name}` does not declare {}: `coflyers sim` rejects the scenario until they are \
         removed or the plugin gains them.",
        unknown
            .iter()
            .map(|k| format!("`swarm.{name}.{k}`"))
            .collect::<Vec<_>>()
            .join(", ")
    )]
}

/// The TOML text: header, notes, sections.
fn render(
    label: &str,
    opts: &ImportOptions,
    notes: &[String],
    sections: &[emit::Section],
) -> String {
    let mut header = vec![
        format!("Imported from the CoFlyers file `{label}` by `coflyers import`."),
        "Generated: edit the XML and import again rather than editing this file.".to_string(),
    ];
    header.extend(opts.header.iter().cloned());
    header.push(String::new());
    header.push(
        "Every number is as the original sees it at run time: rounded to 12 decimals by its".into(),
    );
    header.push("`%.12f` write-out (initial positions and map models are not rounded).".into());
    if !notes.is_empty() {
        header.push(String::new());
        header.push("Not imported or not equivalent:".into());
        for n in notes {
            header.extend(wrap(&format!("- {n}"), 96));
        }
    }
    emit::render(&header, sections)
}

/// `text` broken at blanks into lines of at most `width` characters; continuation lines are
/// indented by two blanks.
pub(crate) fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let indent = if lines.is_empty() { 0 } else { 2 };
        if !line.is_empty() && indent + line.chars().count() + 1 + word.chars().count() > width {
            lines.push(format!("{}{line}", " ".repeat(indent)));
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        let indent = if lines.is_empty() { 0 } else { 2 };
        lines.push(format!("{}{line}", " ".repeat(indent)));
    }
    lines
}
