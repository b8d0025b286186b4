//! Reading the XML tree (roxmltree) into parameters and modules, as the original's `parseXML`:
//! every element with an attribute is a parameter (its first attribute's value), every other
//! element a module; text and comments are ignored; `<model>` children of `<map>` are renamed
//! `model1`, `model2`, … in document order.

use super::error::ImportError;

/// Deepest element nesting of a `parameters.xml` (the original's files nest 5 levels); the
/// tree is walked recursively, so the bound keeps hostile files off the stack's end.
pub const MAX_XML_DEPTH: usize = 64;

/// One parameter element.
#[derive(Clone, Debug)]
pub(crate) struct Param {
    /// Full dotted name, e.g. `CoFlyers.swarm.Vasarhelyi.v_max` (may hold `-` for several
    /// outputs).
    pub name: String,
    /// The attribute value.
    pub text: String,
    /// 1-based line of the element.
    pub line: usize,
    /// STL and terrain file names: kept as text, never evaluated.
    pub keep_text: bool,
}

impl Param {
    /// The names that receive the value: `a-b` gives `prefix.a` and `prefix.b`.
    pub fn outputs(&self) -> Vec<String> {
        let (prefix, leaf) = match self.name.rfind('.') {
            Some(p) => (&self.name[..=p], &self.name[p + 1..]),
            None => ("", self.name.as_str()),
        };
        leaf.split('-').map(|l| format!("{prefix}{l}")).collect()
    }

    /// The last segment of the name.
    pub fn leaf(&self) -> &str {
        self.name.rsplit('.').next().unwrap_or(&self.name)
    }
}

/// A module element and what it contains, in document order.
#[derive(Clone, Debug, Default)]
pub(crate) struct Module {
    /// Full dotted name (`CoFlyers` for the root).
    pub name: String,
    /// 1-based line of the element.
    pub line: usize,
    /// Indices into the parameter list.
    pub params: Vec<usize>,
    pub subs: Vec<Module>,
}

impl Module {
    /// The last segment of the name.
    pub fn leaf(&self) -> &str {
        self.name.rsplit('.').next().unwrap_or(&self.name)
    }

    /// The direct submodule called `leaf`.
    pub fn sub(&self, leaf: &str) -> Option<&Module> {
        self.subs.iter().find(|m| m.leaf() == leaf)
    }

    /// Every module name in the tree.
    pub fn all_names(&self, out: &mut Vec<String>) {
        out.push(self.name.clone());
        for s in &self.subs {
            s.all_names(out);
        }
    }
}

/// Parses `text`; `file` names it in errors.
pub(crate) fn read(text: &str, file: &str) -> Result<(Module, Vec<Param>), ImportError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        let pos = e.pos();
        ImportError::Xml {
            file: file.to_string(),
            line: pos.row as usize,
            column: pos.col as usize,
            message: e.to_string(),
        }
    })?;
    let root = doc.root_element();
    if root.tag_name().name() != "CoFlyers" {
        return Err(ImportError::File {
            file: file.to_string(),
            message: format!(
                "the root element is <{}>, expected <CoFlyers>",
                root.tag_name().name()
            ),
        });
    }
    let mut params = Vec::new();
    // Line starts once, then a binary search per element: `text_pos_at` scans from the start of
    // the text each time, which made importing 80k elements quadratic (15 s).
    let starts = line_starts(text);
    let line = |n: roxmltree::Node| starts.partition_point(|&s| s <= n.range().start);
    let mut top = Module {
        name: "CoFlyers".into(),
        line: line(root),
        ..Default::default()
    };
    let mut walker = Walker {
        params: &mut params,
        line: &line,
        file,
    };
    walker.walk(root, &mut top, 1)?;
    Ok((top, params))
}

/// Byte offsets at which each line starts (the first is 0).
fn line_starts(text: &str) -> Vec<usize> {
    std::iter::once(0)
        .chain(text.match_indices('\n').map(|(i, _)| i + 1))
        .collect()
}

/// The state of one tree walk.
struct Walker<'a> {
    params: &'a mut Vec<Param>,
    line: &'a dyn Fn(roxmltree::Node) -> usize,
    file: &'a str,
}

impl Walker<'_> {
    /// Reads the children of `node` (at nesting `depth`, the root being 1) into `module`.
    fn walk(
        &mut self,
        node: roxmltree::Node,
        module: &mut Module,
        depth: usize,
    ) -> Result<(), ImportError> {
        if depth > MAX_XML_DEPTH {
            return Err(ImportError::Element {
                file: self.file.to_string(),
                line: (self.line)(node),
                element: module.name.clone(),
                message: format!("elements nested deeper than {MAX_XML_DEPTH} levels"),
            });
        }
        let line = self.line;
        let is_map = module.name == "CoFlyers.map";
        let mut models = 0;
        for child in node.children().filter(roxmltree::Node::is_element) {
            let mut tag = child.tag_name().name().to_string();
            if is_map && tag == "model" {
                models += 1;
                tag = format!("model{models}");
            }
            let name = format!("{}.{tag}", module.name);
            if let Some(attr) = child.attributes().next() {
                let keep_text = (module.name.starts_with("CoFlyers.map.model") && tag == "stl")
                    || (module.name == "CoFlyers.map.terrain" && tag == "png");
                module.params.push(self.params.len());
                self.params.push(Param {
                    name,
                    text: attr.value().to_string(),
                    line: line(child),
                    keep_text,
                });
            } else {
                let mut sub = Module {
                    name,
                    line: line(child),
                    ..Default::default()
                };
                self.walk(child, &mut sub, depth + 1)?;
                module.subs.push(sub);
            }
        }
        Ok(())
    }
}
