//! Finding the plugin entry symbol in a shared library's dynamic symbol table.

use object::{Object, ObjectSymbol};

use coflyers_abi::ENTRY_SYMBOL_PREFIX;

/// The single exported symbol starting with [`ENTRY_SYMBOL_PREFIX`].
///
/// Errors name what was found: no entry (not a coflyers plugin) or several (ambiguous).
pub fn find_entry_symbol(image: &[u8]) -> Result<String, String> {
    let file = object::File::parse(image).map_err(|e| format!("not a shared library: {e}"))?;
    let mut found: Vec<String> = Vec::new();
    for sym in file.dynamic_symbols() {
        if let Ok(name) = sym.name() {
            // Mach-O prefixes C symbols with an underscore.
            let name = name
                .strip_prefix('_')
                .filter(|n| n.starts_with(ENTRY_SYMBOL_PREFIX))
                .unwrap_or(name);
            if name.starts_with(ENTRY_SYMBOL_PREFIX)
                && sym.is_definition()
                && !found.iter().any(|f| f == name)
            {
                found.push(name.to_string());
            }
        }
    }
    match found.len() {
        0 => Err(format!(
            "no exported symbol starting with `{ENTRY_SYMBOL_PREFIX}` (is it a coflyers plugin built with export_plugin!?)"
        )),
        1 => Ok(found.pop().unwrap_or_default()),
        _ => Err(format!(
            "several plugin entry symbols: {}",
            found.join(", ")
        )),
    }
}
